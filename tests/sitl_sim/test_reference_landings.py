"""Behaviour reference: fixed lockstep landings compared to the stored reference to the last bit.

A refactor keeps this passing. A deliberate behaviour change regenerates the reference with
``python -m sitl_sim.campaign.reference --write`` and says in its commit message why and what was
measured.
"""

from __future__ import annotations

import copy

from sitl_sim.campaign.reference import (
    CASES,
    REFERENCE_PATH,
    REGENERATE_COMMAND,
    compare,
    fly_case,
    fly_cases,
    load_reference,
)


def test_reference_landings_identical_to_the_last_bit() -> None:
    reference = load_reference()
    assert [r["case"] for r in reference] == [c.name for c in CASES], "the reference lists other cases"
    problems = compare(reference, fly_cases())
    assert not problems, (
        "landings differ from the stored reference "
        f"({REFERENCE_PATH.name}):\n  " + "\n  ".join(problems) + "\nIf the change is deliberate, "
        f"regenerate with `{REGENERATE_COMMAND}` and say why and what was measured in the commit."
    )


def test_the_digest_sees_one_ulp_and_compare_names_the_field() -> None:
    reference = load_reference()
    changed = copy.deepcopy(reference)
    tilt = float.fromhex(changed[0]["tilt_deg"])
    changed[0]["tilt_deg"] = (tilt + tilt * 2.0**-52).hex()
    problems = compare(reference, changed)
    assert len(problems) == 1
    assert "tilt_deg" in problems[0]
    assert compare(reference, reference[1:]) == [f"{reference[0]['case']}: not flown"]


def test_a_case_flown_twice_gives_the_same_record() -> None:
    short = min(CASES, key=lambda c: c.max_sim_s)
    first, second = fly_case(short), fly_case(short)
    assert first == second
    assert first["ticks"] > 0
    assert len(first["digest"]) == 64
