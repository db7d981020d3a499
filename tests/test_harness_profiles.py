"""Bound profiles: an SLFM FMU that is not ours, built here as a new user would (pythonfmu, the
thesis's printed A and b of section 2.3, exact zero-order hold), is faithful by engineering
standards but not exact to rounding. It passes the engineering profile, fails the strict one,
and a 1 % change of its input gain fails engineering too."""
from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from flexlink.harness.validate import validate
from harness_support import HARNESS, copy_case

# the printed matrices of the SLFM (equation 2.21 with p1..p4 as printed)
PRINTED_A = [[0, 0, 1, 0], [0, 0, 0, 1], [0, 212.7091, -19.6573, 0], [0, -616.9655, 19.6573, 0]]
PRINTED_B = [0, 0, 34.6024, -34.6024]


def printed_matrix_fmu(folder: Path, name: str, b_scale: float = 1.0) -> Path:
    from pythonfmu import FmuBuilder
    script = folder / f"{name}.py"
    script.write_text(textwrap.dedent(f"""
        import numpy as np
        from scipy.linalg import expm
        from pythonfmu import Fmi2Causality, Fmi2Slave, Real

        A = np.array({PRINTED_A}, dtype=float)
        B = {b_scale!r} * np.array({PRINTED_B}, dtype=float)
        NAMES = ("theta", "alpha", "theta_dot", "alpha_dot")


        class {name}(Fmi2Slave):
            author = "a user"
            description = "SLFM from the printed A and b, exact zero-order hold"

            def __init__(self, **kwargs):
                super().__init__(**kwargs)
                self.V_m = 0.0
                self.x = [0.0] * 4
                self.h = None
                self.register_variable(Real("V_m", causality=Fmi2Causality.input))
                for i, n in enumerate(NAMES):
                    setattr(self, n, 0.0)
                    self.register_variable(Real(n, causality=Fmi2Causality.output))

            def do_step(self, current_time, step_size):
                if self.h != step_size:
                    augmented = np.zeros((5, 5))
                    augmented[:4, :4], augmented[:4, 4] = A, B
                    phi = expm(augmented * step_size)
                    self.ad, self.bd, self.h = phi[:4, :4].tolist(), phi[:4, 4].tolist(), step_size
                # plain floats: for 4 states cheaper than numpy's per-call overhead
                x, u = self.x, self.V_m
                self.x = [sum(a * xi for a, xi in zip(row, x)) + b * u for row, b in zip(self.ad, self.bd)]
                for n, value in zip(NAMES, self.x):
                    setattr(self, n, value)
                return True
        """))
    return Path(FmuBuilder.build_FMU(script, dest=folder / f"{name}.fmu"))


@pytest.fixture(scope="module")
def user_fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("user_fmus")
    return printed_matrix_fmu(folder, "user_slfm"), printed_matrix_fmu(folder, "user_slfm_b1pc", 1.01)


def run(tmp_path, fmus, cases, profile=None):
    lines = []
    code = validate(scenario_paths=[str(HARNESS / c) for c in cases], fmu_paths=[str(f) for f in fmus],
                    report=tmp_path / "report", profile=profile, out=lines.append)
    return code, "\n".join(lines)


def verdict(text: str, case: str) -> str:
    """PASS or FAIL of one case in the summary table."""
    return next(line.split()[1] for line in text.splitlines() if line.startswith(case + " "))


@pytest.mark.slow  # validation runs
def test_printed_matrix_fmu_passes_engineering_by_default_and_1pc_gain_error_fails(tmp_path, user_fmus):
    code, text = run(tmp_path, user_fmus, ["slfm_pulse"])
    assert "bounds: engineering profile (2 cases)" in text
    assert verdict(text, "slfm_pulse[user_slfm]") == "PASS"
    # a 1 % gain error moves every output by 1 % of its range, ten times the bound
    assert verdict(text, "slfm_pulse[user_slfm_b1pc]") == "FAIL"
    assert "max |error| / range 0.01 > 0.001" in text
    assert code == 1


@pytest.mark.slow  # a validation run
def test_printed_matrix_fmu_fails_strict(tmp_path, user_fmus):
    code, text = run(tmp_path, user_fmus[:1], ["slfm_pulse"], profile="strict")
    assert code == 1 and "bounds: strict profile (1 case)" in text
    # the errors a new user saw: 1.8e-5 rad on theta (1e-8 allowed; 1e-3 of its 0.885 rad range
    # would be 8.9e-4) and 1e-4 rad/s on theta_dot
    assert "theta: max |error| 1.82e-05 > 1e-08" in text
    assert "theta_dot: max |error| 0.0001 > 1e-07" in text


def test_unknown_profile_is_unusable_input(tmp_path, user_fmus):
    from flexlink.inputs.errors import InputError
    with pytest.raises(InputError, match="--profile: unknown profile 'lenient'"):
        run(tmp_path, user_fmus[:1], ["slfm_pulse"], profile="lenient")


def own_bounds_case(root: Path) -> Path:
    """slfm_pulse as a user's lab scenario: the same run with bounds of their own for theta and
    alpha only, and no [profiles.engineering]."""
    case = copy_case("slfm_pulse", root)
    text = (case / "scenario.toml").read_text()
    text = text[:text.index("[outputs.")] + "[outputs.theta]\nmax_abs = 1e-4\n[outputs.alpha]\nmax_abs = 1e-4\n"
    (case / "scenario.toml").write_text(text)
    return case


@pytest.mark.slow  # validation runs
def test_a_scenario_with_only_its_own_bounds_holds_every_fmu_to_them(tmp_path, user_fmus):
    case = own_bounds_case(tmp_path / "cases")
    lines = []
    code = validate(scenario_paths=[str(case)], fmu_paths=[str(user_fmus[0])], report=tmp_path / "report",
                    out=lines.append)
    text = "\n".join(lines)
    # the user's own FMU, not ours, is held to the scenario's one bound set: theta's 1.8e-5 rad
    # error (see above) is inside the user's 1e-4
    assert code == 0 and "bounds: strict profile (1 case)" in text
    assert verdict(text, "slfm_pulse[user_slfm]") == "PASS"


def test_asking_for_a_profile_the_scenario_lacks_names_the_way_out(tmp_path, user_fmus):
    from flexlink.inputs.errors import InputError
    case = own_bounds_case(tmp_path / "cases")
    with pytest.raises(InputError, match=r"scenario.toml: this scenario has no \[profiles.engineering\] "
                                         r"table; add one, or pass --profile strict"):
        validate(scenario_paths=[str(case)], fmu_paths=[str(user_fmus[0])], report=tmp_path / "report",
                 profile="engineering", out=print)
    assert not (tmp_path / "report").exists()
