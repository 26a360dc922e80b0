"""How closed-loop insertions fail: where the peg is relative to the socket when an episode ends.

    maeact diagnose insertion_endpoint --ckpt runs/cpu-study-2/<row>/seed0/last.pt [...]
        [--episodes 30] [--no-te] [--group G] [--out <file>.json]

For every checkpoint, the first ``--episodes`` insertion episodes of the first REPORTED evaluation seed group as
`maeact eval --group G` plays them (:func:`maeact.diagnose.harness.closed_loop`: the successes agree with an
eval.json of that G), and at every step the peg's pose in the socket's frame: the axial gap between the peg's end
face and the pin's (0 = touching, the success stage; the pin sits on the socket's axis at its centre), the lateral
offset of the peg's axis from the socket's (the peg must be within 8 mm of it to enter the 36 mm bore with its 20 mm
section) and the angle between the two axes. The closest approach is the step where the peg's face is nearest the
pin's face; the table splits the episodes by how the approach ended, at the first peg-socket contact (reward stage
3): a clean entry (the first contact is already at the pin) or the peg's face on the socket's rim (more than 1 cm
short of the pin), each with its successes; then the failed episodes' median gap, lateral offset and angle at their
closest approach, and the median lateral offset at the first contact of failed and of successful episodes.
A policy that fails with the peg aligned but short pushes too little; one that fails with the peg off-axis or
tilted misaims, which is where precision in the last phases shows.
"""

from __future__ import annotations

import argparse

import numpy as np

from maeact.diagnose.harness import Diagnostic, closed_loop, closed_loop_options

CONTACT_STAGE = 3
"""Insertion's reward stage 3: the lifted peg touches the socket (how the approach ends, before insertion)."""
CONTACT_KEYS = ("step_at_contact", "gap_cm_at_contact", "lateral_mm_at_contact", "angle_deg_at_contact")
RIM_GAP_CM = 1.0
"""A first contact further than this from the pin is the peg's face on the socket's rim (the mouth is 2 cm out)."""


def peg_in_socket(physics) -> tuple[float, float, float]:
    """(axial gap between the peg's and the pin's end faces m, lateral offset m, angle deg), socket frame."""
    m, d = physics.model, physics.data
    peg, pin = m.name2id("red_peg", "geom"), m.name2id("pin", "geom")
    socket_rot = d.geom_xmat[pin].reshape(3, 3)  # the pin is fixed in the socket, on its axis
    rel = socket_rot.T @ (d.geom_xpos[peg] - d.geom_xpos[pin])
    gap = abs(rel[0]) - m.geom_size[peg][0] - m.geom_size[pin][0]  # boxes: size = half-extents, x the long axis
    peg_axis = d.geom_xmat[peg].reshape(3, 3)[:, 0]
    angle = np.degrees(np.arccos(np.clip(abs(peg_axis @ socket_rot[:, 0]), 0.0, 1.0)))
    return float(gap), float(np.hypot(rel[1], rel[2])), float(angle)


class PegPose:
    """The step probe: the peg's pose in the socket's frame and the reward stage at every step."""

    def __init__(self, task: str) -> None:
        self.poses: list[tuple[float, float, float]] = []
        self.stages: list[int] = []

    def step(self, env, td) -> None:
        self.poses.append(peg_in_socket(env.sim.physics))
        self.stages.append(int(td["next", "reward"].item()))

    def record(self) -> dict:
        gap, lateral, angle = (np.array(self.poses).T * [[100.0], [1000.0], [1.0]]).tolist()  # cm, mm, deg
        closest = int(np.argmin(np.hypot(np.maximum(gap, 0.0), np.array(lateral) / 10)))  # face nearest the pin's
        contact = next((t for t, r in enumerate(self.stages) if r >= CONTACT_STAGE), None)
        return {"closest_gap_cm": gap[closest], "lateral_mm_at_closest": lateral[closest],
                "angle_deg_at_closest": angle[closest], "final_gap_cm": gap[-1],
                "final_lateral_mm": lateral[-1], "step_at_contact": contact,
                "gap_cm_at_contact": None if contact is None else gap[contact],
                "lateral_mm_at_contact": None if contact is None else lateral[contact],
                "angle_deg_at_contact": None if contact is None else angle[contact]}  # fmt: skip


def median(episodes: list[dict], key: str) -> float | None:
    values = [e[key] for e in episodes if e[key] is not None]
    return float(np.median(values)) if values else None


def summary(episodes: list[dict]) -> dict:
    failed = [e for e in episodes if not e["success"]]
    succeeded = [e for e in episodes if e["success"]]
    contact = [e for e in episodes if e["gap_cm_at_contact"] is not None]
    rim = [e for e in contact if e["gap_cm_at_contact"] > RIM_GAP_CM]
    clean = [e for e in contact if e["gap_cm_at_contact"] <= RIM_GAP_CM]
    out = {"episodes": len(episodes), "success": len(succeeded), "failed": len(failed),
           "clean_entry": len(clean), "clean_entry_success": sum(e["success"] for e in clean),
           "rim_first": len(rim), "rim_first_success": sum(e["success"] for e in rim),
           "no_contact": len(episodes) - len(contact),
           "failed_off_axis_8mm": sum(e["lateral_mm_at_closest"] > 8.0 for e in failed)}  # fmt: skip
    for k in ("closest_gap_cm", "lateral_mm_at_closest", "angle_deg_at_closest"):
        out[f"failed_median_{k}"] = median(failed, k)
    for group, members in (("failed", failed), ("succeeded", succeeded)):
        for k in CONTACT_KEYS:
            out[f"{group}_median_{k}"] = median(members, k)
    return out


TABLE_HEAD = (
    "| checkpoint | success | clean entry (first contact at the pin): success | rim first: success | no contact "
    "| failed, at the closest approach (median): gap cm / lateral mm / angle deg "
    "| lateral mm at first contact (median), failed / succeeded |\n" + "| --- " * 7 + "|"
)


def table_row(name: str, s: dict) -> str:
    def cell(v: float | None) -> str:
        return "-" if v is None else f"{v:.1f}"

    closest = " / ".join(cell(s[f"failed_median_{k}"]) for k in ("closest_gap_cm", "lateral_mm_at_closest",
                                                                  "angle_deg_at_closest"))  # fmt: skip
    lateral = f"{cell(s['failed_median_lateral_mm_at_contact'])} / {cell(s['succeeded_median_lateral_mm_at_contact'])}"
    return (f"| {name} | {s['success']}/{s['episodes']} | {s['clean_entry_success']}/{s['clean_entry']} | "
            f"{s['rim_first_success']}/{s['rim_first']} | {s['no_contact']} | {closest} | {lateral} |")  # fmt: skip


def run(args: argparse.Namespace) -> dict:
    """checkpoint -> ``{"summary", "episodes"}`` of its insertion episodes."""
    return {name: per["insertion"] for name, per in closed_loop(args, PegPose, summary, ("insertion",)).items()}


def markdown(document: dict, args: argparse.Namespace | None = None) -> str:
    return "\n".join([TABLE_HEAD, *(table_row(name, summary(r["episodes"])) for name, r in document.items())])


DIAGNOSTIC = Diagnostic(name="insertion_endpoint", help=__doc__, run=run, markdown=markdown, episodes=30,
                        options=closed_loop_options)  # fmt: skip
