"""The public face theory.existence: every name it lists is the function of its home module, and bad input is refused by name.

References: the home modules themselves (theory.coefficients, theory.admissibility,
theory.verdict) — the face must add nothing of its own — and the rule that every
ValueError names the offending parameter.
"""
from __future__ import annotations

import pytest

from theory import existence

BAD_EXISTENCE = [
    ("max_abs_v0_over_c", (float("nan"),), {}, "tau_r_over_g"),
    ("max_abs_v0_over_c", (0.5,), dict(nu=0.7), "nu"),
    ("max_abs_v0_over_c", (0.5,), dict(nu=float("nan")), "nu"),
    ("max_abs_v0_over_c", (0.5,), dict(sigma_r_over_g=float("inf")), "sigma_r_over_g"),
    ("is_admissible", (1.0, 0.5), {}, "v0_over_c"),
    ("is_admissible", (float("nan"), 0.5), {}, "v0_over_c"),
    ("is_admissible", (0.1, float("nan")), {}, "tau_r_over_g"),
    ("is_admissible", (0.1, 0.5), dict(nu=-0.1), "nu"),
    ("margin", (-1.2, 0.5), {}, "v0_over_c"),
    ("margin", (0.1, float("-inf")), {}, "tau_r_over_g"),
    ("margin", (0.1, 0.5), dict(nu=0.51), "nu"),
]


@pytest.mark.parametrize("fn,args,kwargs,name", BAD_EXISTENCE,
                         ids=[f"{f}-{n}-{i}" for i, (f, _, _, n) in enumerate(BAD_EXISTENCE)])
def test_existence_rejects_bad_parameters(fn, args, kwargs, name):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        getattr(existence, fn)(*args, **kwargs)


def test_every_listed_name_is_its_home_modules_object():
    from theory import admissibility, coefficients, verdict

    homes = {}
    for mod in (coefficients, admissibility, verdict):
        homes.update({name: getattr(mod, name) for name in mod.__all__})
    assert set(existence.__all__) <= set(homes)
    for name in existence.__all__:
        assert getattr(existence, name) is homes[name], name


def test_the_face_answers_like_the_home_modules():
    """classify through the face is the verdict's classify (the pipeline's one call per wave)."""
    from theory import verdict

    assert existence.classify(-0.1, 0.5, nu=0.46) == verdict.classify(-0.1, 0.5, nu=0.46)

