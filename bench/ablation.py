"""What each correction of SPEC section 3 is worth: ftag with one article item put back at a time.

For each item the corrected controller (``ftag``) runs Example 1 and 2 with just that item as
printed in the article, everything else corrected; the last rows are ``published`` (all items as
printed) and ``baseline``. Prints a Markdown table of status, steady hull distance and errors.

    python bench/ablation.py [--duration 60] [--scenario example2 ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from fomuav_link.control import make_controller
from fomuav_link.control.ftag import FTAG
from fomuav_link.metrics import compute_metrics
from fomuav_link.scenario import apply_overrides, load_scenario, parse_scenario, scenario_to_dict
from fomuav_link.sim import simulate

ITEMS = [
    ("ftag (all corrections)", {}, None),
    ("3.1 leader term with minus (2.6)", {"leader_sign": -1}, None),
    ("3.2 surface without ev (3.1)", {"velocity_in_surface": False}, None),
    ("3.3 mass law with plus (3.3)", {"mass_sign": +1.0}, None),
    ("3.3 mass law without projection", {"mass_projection": False}, None),
    ("3.3/3.8 NN law with minus (3.4)", {"nn_sign": -1.0}, None),
    ("3.4 vertical bound +-5 N as printed", {}, "printed_saturation"),
]


def _law(sc, changes):
    return make_controller(sc, len(sc.followers), dataclasses.replace(FTAG, **changes))


def _printed_saturation(sc):
    d = scenario_to_dict(sc)
    for f in d["followers"]:
        f["vehicle"]["saturation"] = {"lower": [-5.0, -5.0, -5.0], "upper": [5.0, 5.0, 5.0]}
    return parse_scenario(d)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--scenario", nargs="*", default=["example1", "example2"])
    args = ap.parse_args()
    print(
        "| scenario | variant | status | steady hull distance (m) | steady max error (m) | conv. time (s) | final m_hat mean (kg) | wall (s) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name in args.scenario:
        sc0 = apply_overrides(load_scenario(name), duration=args.duration)
        cases = [(label, changes, scen) for label, changes, scen in ITEMS]
        cases += [("published (all as printed)", None, "published"), ("baseline", None, "baseline")]
        for label, changes, special in cases:
            sc = sc0
            if special == "printed_saturation":
                sc = _printed_saturation(sc0)
            elif special in ("published", "baseline"):
                sc = apply_overrides(sc0, controller=special)
            ctrl = _law(sc, changes) if changes else None
            t0 = time.perf_counter()
            res = simulate(sc, controller=ctrl)
            m = compute_metrics(res)
            wall = time.perf_counter() - t0

            def f(v):
                return "n/a" if v is None or v != v else f"{v:.3g}"

            print(
                f"| {name} | {label} | {m.status} | {f(m.hull_distance_steady)} | {f(m.max_error_steady)} | "
                f"{f(m.convergence_time)} | {res.m_hat[-1].mean():.3g} | {wall:.1f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
