"""service_guard: an exception inside a service callback becomes a refusal, logged; the
callback's own answers pass through untouched."""

from hrp2_description.node_main import service_guard


class _Log:
    def __init__(self):
        self.errors = []

    def error(self, text):
        self.errors.append(text)


def _fails(request, response):
    raise IndexError('index 3 is out of bounds for axis 0 with size 0')


def test_an_exception_becomes_a_refusal_with_its_reason():
    from hrp2_interfaces.srv import CheckFeasibility, ExecutePlan
    from std_srvs.srv import Trigger
    for srv in (ExecutePlan, Trigger, CheckFeasibility):
        log = _Log()
        response = srv.Response()
        for flag in ('accepted', 'success', 'feasible'):
            if hasattr(response, flag):
                setattr(response, flag, True)
        out = service_guard(log, '/x', _fails)(srv.Request(), response)
        assert out is response
        assert not any(getattr(out, f) for f in ('accepted', 'success', 'feasible')
                       if hasattr(out, f))
        assert 'IndexError' in out.message and '/x' in out.message
        assert len(log.errors) == 1 and 'Traceback' in log.errors[0]


def test_answers_pass_through():
    from std_srvs.srv import Trigger

    def answers(request, response):
        response.success, response.message = True, 'done'
        return response
    log = _Log()
    out = service_guard(log, '/y', answers)(Trigger.Request(), Trigger.Response())
    assert out.success and out.message == 'done' and not log.errors


def test_a_coroutine_callback_is_guarded_too():
    """/wbc/execute is a coroutine (it awaits the plan check on another thread): its
    exceptions become refusals the same way, and its answers pass through."""
    import asyncio

    from hrp2_interfaces.srv import ExecutePlan

    async def fails(request, response):
        await asyncio.sleep(0)
        raise ValueError('bad plan')

    async def answers(request, response):
        response.accepted, response.message = True, 'executing'
        return response
    log = _Log()
    guarded = service_guard(log, '/wbc/execute', fails)
    out = asyncio.run(guarded(ExecutePlan.Request(), ExecutePlan.Response(accepted=True)))
    assert not out.accepted and 'ValueError: bad plan' in out.message
    assert len(log.errors) == 1
    out = asyncio.run(service_guard(log, '/x', answers)(ExecutePlan.Request(),
                                                        ExecutePlan.Response()))
    assert out.accepted and out.message == 'executing' and len(log.errors) == 1
