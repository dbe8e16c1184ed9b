"""Run statistics from a recorded bag, shared by both tasks (ROS-free)."""

from __future__ import annotations

import math

from hrp2_tasks.stamps import header_seconds

FALL_BASE_Z_M = 0.4   # a base below this height means the robot fell (DESIGN §8)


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
    ``fell``: base below 0.4 m or a robot–floor contact (a non-foot link on the floor); CoM
    margins come from ``/wbc/state`` while a plan runs (the controller's view).
    """
    contacts = [c for m in bag['/sim/contacts'] for c in m.contacts]
    odom = bag['/odom']
    margins = [s.com_margin for s in bag['/wbc/state'] if s.task_id]
    counted = [c for c in contacts if c.kind == contact_kind and not any(
        g in allowed_geoms for g in (c.geom1, c.geom2))]
    out = {'collisions': len(counted),
           'collision_geoms': sorted({g for c in counted for g in (c.geom1, c.geom2)}),
           'floor_contacts': sum(c.kind == 'robot_floor' for c in contacts),
           'min_com_margin_m': min(margins) if margins else None,
           'max_com_outside_support_m': max(0.0, -min(margins)) if margins else 0.0,
           'sim_duration_s': header_seconds(odom[-1]) if odom else 0.0}
    if odom:
        a, b = odom[0].pose.pose.position, odom[-1].pose.pose.position
        out['base_displacement_m'] = math.dist((a.x, a.y, a.z), (b.x, b.y, b.z))
        out['final_base_x_m'] = b.x
        out['min_base_z_m'] = min(m.pose.pose.position.z for m in odom)
    out['fell'] = bool(out.get('min_base_z_m', 1.0) < FALL_BASE_Z_M or out['floor_contacts'] > 0)
    return out
