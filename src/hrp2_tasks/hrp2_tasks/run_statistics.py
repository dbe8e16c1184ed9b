"""Run statistics from a recorded bag, shared by both tasks (ROS-free)."""

from __future__ import annotations

import math

from hrp2_tasks.stamps import header_seconds

FALL_BASE_Z_M = 0.4   # a base below this height means the robot fell (DESIGN §8)


def read_topics(path, topics) -> dict:
    """Decoded messages of ``topics`` from an MCAP file (topic -> list, log-time order);
    a topic the bag lacks maps to an empty list. Decoded by :mod:`hrp2_tasks.cdr_decoding`
    (``mcap_ros2`` for what it does not handle)."""
    from mcap.reader import make_reader

    from hrp2_tasks.cdr_decoding import bag_decoder, collector_paused
    out: dict = {t: [] for t in topics}
    decoders: dict = {}          # schema id -> its decoder
    with collector_paused(), open(path, 'rb') as stream:
        for schema, channel, message in make_reader(stream).iter_messages(topics=list(topics)):
            decode = decoders.get(schema.id)
            if decode is None:
                decode = decoders[schema.id] = bag_decoder(schema, channel.message_encoding)
            out[channel.topic].append(decode(message.data))
    return out


def run_statistics(bag: dict, contact_kind: str | None = 'robot_obstacle',
                   allowed_geoms: tuple[str, ...] = ()) -> dict:
    """Contacts, fall, CoM margin and base motion over the whole recorded run.

    Args:
        bag: topic -> messages, with '/sim/contacts', '/odom' and '/wbc/state'.
        contact_kind: the Contact kind counted as ``collisions`` ('robot_obstacle' for the
            step-over; 'robot_object' for the pivot); None counts nothing.
        allowed_geoms: robot geoms whose contacts of that kind are intended (the palms on
            the box): not counted.

    ``collisions``: such contacts summed over the ``/sim/contacts`` messages (one per tick);
    ``fell``: base below 0.4 m or a robot–floor contact (a non-foot link on the floor);
    ``leg_contacts``: one leg touching the other, summed like ``collisions``;
    ``min_com_margin_m`` / ``max_com_outside_support_m``: measured (:func:`measured_com_margin`,
    every recorded state); ``min_com_margin_controller_m``: the controller's view
    (``/wbc/state`` while a plan runs: its CoM estimate against the planned support).
    """
    contacts = [c for m in bag['/sim/contacts'] for c in m.contacts]
    odom = bag['/odom']
    margins = [s.com_margin for s in bag['/wbc/state'] if s.task_id]
    counted = [c for c in contacts if c.kind == contact_kind and not any(
        g in allowed_geoms for g in (c.geom1, c.geom2))]
    out = {'collisions': len(counted),
           'collision_geoms': sorted({g for c in counted for g in (c.geom1, c.geom2)}),
           'floor_contacts': sum(c.kind == 'robot_floor' for c in contacts),
           'leg_contacts': sum(c.kind == 'robot_self' for c in contacts),
           'min_com_margin_controller_m': min(margins) if margins else None,
           'sim_duration_s': header_seconds(odom[-1]) if odom else 0.0}
    measured = measured_com_margin(bag, every=1)['min_com_margin_m']
    out['min_com_margin_m'] = measured
    out['min_com_margin_source'] = ('measured: CoM of the recorded joint states and base pose '
                                    'vs the hull of the sole-floor contacts the sim measured')
    out['max_com_outside_support_m'] = max(0.0, -measured) if measured is not None else 0.0
    if odom:
        a, b = odom[0].pose.pose.position, odom[-1].pose.pose.position
        out['base_displacement_m'] = math.dist((a.x, a.y, a.z), (b.x, b.y, b.z))
        out['final_base_x_m'] = b.x
        out['min_base_z_m'] = min(m.pose.pose.position.z for m in odom)
    out['fell'] = bool(out.get('min_base_z_m', 1.0) < FALL_BASE_Z_M or out['floor_contacts'] > 0)
    return out


CORNER_TOLERANCE_M = 0.001   # a touching sole's corner this close to the floor supports


def measured_com_margin(bag: dict, every: int = 10) -> dict:
    """CoM margin measured in the simulation, independent of the controller's view.

    The CoM is recomputed (Pinocchio) from each recorded ``/joint_states`` and the ``/odom``
    base pose of the same stamp; the support polygon is the convex hull of the sole–floor
    contact points the sim measured at that stamp (``/sim/contacts``, kind ``sole_floor``),
    so a sole that lifts, tilts onto an edge or slides changes it. MuJoCo reports only the
    corners that sink into its soft floor: a loaded sole rolled by 0.8 deg sinks its outer
    edge 1.7 mm and holds its inner one 0.05 mm above the floor, which alone would read as a
    support line and a CoM 120 mm outside it. So the corners of a touching sole that are
    within ``CORNER_TOLERANCE_M`` of the floor (the recorded pose put into the model) count
    as support too.

    Args:
        bag: topic -> messages, with '/joint_states', '/odom' and '/sim/contacts'.
        every: use every n-th joint state.

    Returns:
        {'min_com_margin_m' (None without data), 'times', 'margins', 'coms' (N, 2)}.
    """
    import numpy as np
    import pinocchio as pin

    from hrp2_description.joint_names import JOINT_NAMES
    from hrp2_description.robot_model import configuration, load_pinocchio_model, \
        robot_geometry
    from hrp2_tasks.balance import convex_hull, polygon_margin, sole_corner_offsets

    def key(msg):
        return msg.header.stamp.sec, msg.header.stamp.nanosec
    model = load_pinocchio_model()
    data = model.createData()
    states = bag['/joint_states'][::every]
    used = {key(js) for js in states}    # only their contacts are gone through
    odom = {key(m): m for m in bag['/odom']}
    support = {key(m): [(c.geom2 if c.geom1 == 'floor' else c.geom1,
                         (c.position.x, c.position.y)) for c in m.contacts
                        if c.kind == 'sole_floor'] for m in bag['/sim/contacts']
               if key(m) in used}
    g = robot_geometry()
    soles = {f'{side}_sole_collision': (model.getFrameId(f'{side}_sole'), sole_corner_offsets(
        g.foot_front, g.foot_back, g.foot_inner, g.foot_outer, left=side == 'l'))
        for side in 'lr'}
    times, margins, coms = [], [], []
    for js in states:
        od, points = odom.get(key(js)), support.get(key(js))
        if od is None or not points:
            continue
        index = {n: i for i, n in enumerate(js.name)}
        p, r = od.pose.pose.position, od.pose.pose.orientation
        q = configuration(model, [js.position[index[n]] for n in JOINT_NAMES],
                          (p.x, p.y, p.z), (r.x, r.y, r.z, r.w))
        com = pin.centerOfMass(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        flat = [xy for _, xy in points]
        for geom in {name for name, _ in points} & soles.keys():
            frame, corners = soles[geom]
            pose = data.oMf[frame]
            world = pose.translation + corners @ pose.rotation.T
            flat += [tuple(c[:2]) for c in world if c[2] <= CORNER_TOLERANCE_M]
        hull = convex_hull(np.array(flat))
        times.append(header_seconds(js))
        margins.append(polygon_margin(com[:2], hull) if len(hull) >= 3 else
                       -float(np.min(np.linalg.norm(hull - com[:2], axis=1))))  # on an edge
        coms.append(com[:2].copy())
    return {'min_com_margin_m': float(min(margins)) if margins else None,
            'times': np.array(times), 'margins': np.array(margins),
            'coms': np.array(coms).reshape(-1, 2)}
