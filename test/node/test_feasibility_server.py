"""The feasibility service over real DDS: valid and bad requests."""

import json

from hrp2_bringup.graph import NodeSpec
from hrp2_interfaces.srv import CheckFeasibility

SERVER = NodeSpec('feasibility_service', 'feasibility_server', use_sim_time=False,
                  wait_for_services=('/feasibility/check',))


def _check(graph, depth, height):
    return graph.call(CheckFeasibility, '/feasibility/check',
                      CheckFeasibility.Request(depth=depth, height=height))


def test_valid_and_bad_requests(graph):
    graph.start(SERVER)
    ok = _check(graph, 0.05, 0.15)
    assert ok.feasible, ok.message
    assert ok.max_height_for_depth > 0.15
    assert ok.max_depth_for_height > 0.05
    assert ok.step_length_vo1 > 0.0 and ok.step_length_vo2 > 0.0
    assert 0.5 < ok.waist_z_vo1 < 0.8 and 0.5 < ok.waist_z_vo2 < 0.8
    high = _check(graph, 0.05, 0.6)
    assert not high.feasible and 'exceeds' in high.message
    for depth, height, words in [(float('nan'), 0.1, 'depth is nan'),
                                 (-0.01, 0.1, 'depth = -0.01'),
                                 (0.05, float('inf'), 'height is inf'),
                                 (0.31, 0.1, 'outside the database (0.0..0.3 m)')]:
        bad = _check(graph, depth, height)
        assert not bad.feasible and words in bad.message, bad.message
    assert _check(graph, 0.1, 0.1).feasible  # still serving after bad input


def test_database_of_another_model_is_refused(graph, tmp_path):
    from feasibility_service.database import default_path
    db = json.loads(default_path().read_text())
    db['metadata']['model_hash'] = 'f' * 64
    stale = tmp_path / 'stale.json'
    stale.write_text(json.dumps(db))
    graph.start(NodeSpec('feasibility_service', 'feasibility_server', use_sim_time=False,
                         parameters={'database': str(stale)},
                         wait_for_services=('/feasibility/check',)))
    resp = _check(graph, 0.05, 0.15)
    assert not resp.feasible
    assert 'rebuild' in resp.message and 'build_feasibility_db.py' in resp.message
