#!/usr/bin/env python3
"""The verdict logic of scripts/paper_verdicts.py on synthetic ensembles with known answers.

A base ensemble (four cases, five seeds) is built so that every one of the seven findings,
and the supplementary 1b, 2b, 5b and 7b, agrees. Each perturbation then breaks exactly one
criterion; the test asserts that this verdict, and no other, turns to "disagree". Run by
tests/paper_scripts.rs (or directly: python3 tests/py/test_paper_verdicts.py).
"""

import copy
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "scripts"))
import paper_verdicts as pv  # noqa: E402

# second-regime detachment rates: discrete faster than layer (density effect) by more than
# big faster than little (size effect); DiscreteBig fastest
RATE2 = {"DiscreteBig": 0.08, "DiscreteLittle": 0.06, "LayerOfBig": 0.03, "LayerOfLittle": 0.025}
# damage at depths 5-15: big 4x little (size effect), density a small effect
DAMAGE = {"DiscreteBig": 0.040, "LayerOfBig": 0.036, "DiscreteLittle": 0.010, "LayerOfLittle": 0.009}


def run(case, seed):
    jitter = 1.0 + 0.01 * (seed - 3)
    r2 = RATE2[case] * jitter
    h = [k + 0.5 for k in range(20)]
    broken = [DAMAGE[case] * jitter if 5 <= x < 15 else 0.001 for x in h]
    n = list(range(0, 160, 10))
    return {
        "seed": seed,
        "rates": {
            "first_window": [0.0, 2000.0],
            "second_window": [1e4, 3e4],
            # first regime 5x the second, whatever the case (a near-equal fast start)
            "detach_first": 0.2 * jitter,
            "detach_second": r2,
            "time_to_detached": 150 / r2,
            # by progress: 0 -> 50 at 0.2, 50 -> 150 at the second-regime rate
            "time_to": {"50": 50 / (0.2 * jitter), "150": 50 / (0.2 * jitter) + 100 / r2},
        },
        "series": {"abrasion_time": [2000.0 * k for k in range(len(n))], "detached": n, "broken": [5 * x + seed for x in n]},
        "at_detached": {
            "n_broken": 750, "n_detached": 150, "joints_per_particle": 5.5,
            "decay_length": 2.0, "decay_fit_r2": 0.9, "ssd_decay_length": 1.8, "ssd_decay_fit_r2": 0.95,
            "profiles": {"h": h, "broken_density": broken},
        },
        "at_time": {"bulk_density": 0.15, "roughness_thickness": 4.0, "ssd_thickness": 14.0},
    }


def ensemble():
    return {c: [run(c, k) for k in range(1, 6)] for c in pv.CASES}


def agreeing(runs):
    return {str(v[0]): v[4] for v in pv.verdicts(runs) + pv.verdicts(runs, progress=True)}


def each(runs, f):
    for c in pv.CASES:
        for r in runs[c]:
            f(c, r)


def perturbed(f):
    runs = copy.deepcopy(ensemble())
    f(runs)
    return runs


def main():
    base = agreeing(ensemble())
    assert all(base.values()) and len(base) == 11, base
    cases = [
        # 1: the first regime no faster than twice the second (by time; progress unchanged)
        ("1", lambda runs: each(runs, lambda c, r: r["rates"].update(detach_first=1.5 * r["rates"]["detach_second"]))),
        # 3: one run whose broken joints fall as detachment grows
        ("3", lambda runs: runs["LayerOfBig"][2]["series"].update(broken=list(range(100, 84, -1)))),
        # 4: the LayerOfLittle bulk density 20 % off
        ("4", lambda runs: [s["at_time"].update(bulk_density=0.18) for s in runs["LayerOfLittle"]]),
        # 5: two of five DiscreteLittle fits poor
        ("5", lambda runs: [runs["DiscreteLittle"][k]["at_detached"].update(decay_fit_r2=0.5) for k in (0, 3)]),
        # 5b: the same for the sub-surface fits alone; and a summary without them (collected
        # before they existed) is no fit
        ("5b", lambda runs: [runs["DiscreteLittle"][k]["at_detached"].update(ssd_decay_fit_r2=0.5) for k in (0, 3)]),
        ("5b", lambda runs: [runs["LayerOfBig"][k]["at_detached"].pop("ssd_decay_length") for k in (1, 2)]),
        # 6: big only 1.5x little at both densities
        ("6", lambda runs: each(runs, lambda c, r: pv.SIZE[c] == "little" and r["at_detached"]["profiles"].update(
            broken_density=[x * 4 / 1.5 for x in r["at_detached"]["profiles"]["broken_density"]]))),
    ]
    for finding, f in cases:
        got = agreeing(perturbed(f))
        flipped = sorted(k for k in got if got[k] != base[k])
        assert flipped == [finding], f"breaking finding {finding} flipped {flipped}"
    # 2 and 2b: LayerOfBig fastest in every seed (by time and by progress); the size effect
    # on the rate then outweighs the density effect, so 7 and 7b go with them
    def layer_fastest(runs):
        for r in runs["LayerOfBig"]:
            r["rates"]["detach_second"] = 0.09
            r["rates"]["time_to"]["150"] = r["rates"]["time_to"]["50"] + 100 / 0.09
    got = agreeing(perturbed(layer_fastest))
    assert sorted(k for k in got if not got[k]) == ["2", "2b", "7", "7b"], got
    # 7: the damage set by density instead of size (6 then fails too: big/little near 1)
    def density_damage(runs):
        for c in pv.CASES:
            for r in runs[c]:
                p = r["at_detached"]["profiles"]
                scale = (0.04 if pv.DENSITY[c] == "discrete" else 0.01) / DAMAGE[c]
                p["broken_density"] = [x * scale if 5 <= h < 15 else x for x, h in zip(p["broken_density"], p["h"])]
    got = agreeing(perturbed(density_damage))
    assert sorted(k for k in got if not got[k]) == ["6", "7", "7b"], got
    # a run cut short (a blow-up at t = 1.2e4, inside the second window) has no second-window
    # rate, however steep its slope over the part it covered: nothing flips
    def cut_short(runs):
        r = runs["LayerOfLittle"][0]
        r["series"]["abrasion_time"] = [800.0 * k for k in range(len(r["series"]["detached"]))]
        r["rates"]["detach_second"] = 10.0
    got = agreeing(perturbed(cut_short))
    assert all(got.values()), got
    assert pv.window_rate(perturbed(cut_short)["LayerOfLittle"][0], "detach_second") is None
    # the first regime by progress counts from N_d0, the spheres detached before the abrasion
    r = copy.deepcopy(ensemble()["DiscreteBig"][0])
    r["series"]["detached"][0] = 30
    assert abs(pv.progress_rate(r, 0, 50) - 20 / r["rates"]["time_to"]["50"]) < 1e-12
    print("paper_verdicts: every criterion agrees on the base ensemble and turns on its own perturbation: ok")


if __name__ == "__main__":
    main()
