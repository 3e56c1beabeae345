"""``detwave theory`` from the shell (pipeline.cli.main in-process)."""
import numpy as np
import pandas as pd
import pytest

from pipeline.cli import main
from theory import existence, solve


def test_solve_prints_summary_and_writes_csv(tmp_path, capsys):
    out = tmp_path / "fields.csv"
    rc = main(["theory", "solve", "--nu", "0.35", "--v0-over-c", "0.1", "--tau-r-over-g", "0.5",
               "--sigma-r-over-g", "0.1", "--csv", str(out), "--n", "51"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "admissible (u_x'/V0 >= 0): True" in text and "leading" in text
    df = pd.read_csv(out)
    assert len(df) == 153
    # the CSV holds the solution's values (compared with theory.solve directly)
    sol = solve(0.35, 0.1, 0.5, 0.1)
    inside = np.abs(df.p) < 1
    np.testing.assert_allclose(df.psi[inside], sol.psi(df.p[inside].values), rtol=1e-6)  # CSV has 12 digits
    assert df.ux_over_dx.iloc[0] == 1.0 and df.ux_over_dx.iloc[-1] == 0.0


def test_existence_table_and_single_verdict(capsys):
    assert main(["theory", "existence", "--tau-r-over-g", "0.5", "1.3"]) == 0
    text = capsys.readouterr().out
    assert f"{existence.max_abs_v0_over_c(0.5):.6g}" in text
    assert main(["theory", "existence", "--v0-over-c", "-0.9", "--tau-r-over-g", "0.5"]) == 0
    assert "admissible: False" in capsys.readouterr().out


def test_sif_process_zone_phase(capsys):
    assert main(["theory", "sif", "--v0-over-c", "0.1", "--tau-r-over-g", "0.5", "--dx-um", "80",
                 "--shear-modulus-mpa", "0.5"]) == 0
    assert "KII_pa_sqrt_m" in capsys.readouterr().out
    assert main(["theory", "process-zone", "--nu", "0.5", "--xi", "2"]) == 0
    assert "0.0781" in capsys.readouterr().out
    assert main(["theory", "phase", "--dx-scaled", "0.05", "0.5"]) == 0
    text = capsys.readouterr().out
    assert "steady sliding" in text and "stick-slip" in text


def test_figures_subset(tmp_path, capsys):
    assert main(["theory", "figures", "--out", str(tmp_path / "f"), "--only", "phaseDig"]) == 0
    assert (tmp_path / "f" / "phaseDig.png").stat().st_size > 1000


@pytest.mark.parametrize("argv, where", [
    (["theory", "solve", "--nu", "0.7", "--v0-over-c", "0.1", "--tau-r-over-g", "0.5"], "nu"),
    (["theory", "solve", "--v0-over-c", "1.5", "--tau-r-over-g", "0.5"], "v0_over_c"),
    (["theory", "sif", "--v0-over-c", "0.1", "--tau-r-over-g", "0.5", "--dx-um", "3"], "--shear-modulus-mpa"),
    (["theory", "existence", "--v0-over-c", "0.1"], "--tau-r-over-g"),
    (["theory", "figures", "--out", "X", "--only", "nope"], "names"),
    (["theory", "solve", "--nu", "nan", "--v0-over-c", "0.1", "--tau-r-over-g", "0.5"], "--nu"),
    (["theory", "phase", "--dx-scaled", "inf"], "--dx-scaled"),
])
def test_bad_input_is_one_line_exit_2(argv, where, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("detwave: error:") and where in err and "\n" not in err


def test_existence_condition_gap(capsys):
    """--condition gap: the boundary table and the verdict of a pulse that would overlap the indenter."""
    assert main(["theory", "existence", "--nu", "0.46", "--v0-over-c", "-0.1", "--tau-r-over-g", "0.5",
                 "--condition", "gap"]) == 0
    text = capsys.readouterr().out
    assert "admissible: False" in text and "slip ok: True  gap ok: False  binding: gap" in text
    assert "overlap the indenter" in text
    assert main(["theory", "existence", "--nu", "0.46", "--tau-r-over-g", "0.5", "--condition", "gap"]) == 0
    text = capsys.readouterr().out
    want = existence.max_abs_v0_over_c(0.5, 0.46, branch="+", condition="gap")
    assert "(gap)" in text and f"{want:.6g}" in text


def test_csv_to_standard_output_and_figures_not_overwritten(tmp_path, capsys):
    """`--csv -` writes the table to stdout (the summary to stderr); `theory figures` refuses to
    replace existing figures without --force (as `analyze` refuses an existing result)."""
    import io

    import pandas as pd

    from pipeline.cli import main

    assert main(["theory", "existence", "--nu", "0.46", "--csv", "-"]) == 0
    out = capsys.readouterr().out
    df = pd.read_csv(io.StringIO(out))
    assert list(df.columns[:2]) == ["tau_r_over_g", "v0_over_c_plus"] and len(df) == 21
    assert not (tmp_path / "-").exists()
    assert main(["theory", "figures", "--out", str(tmp_path), "--only", "phaseDig"]) == 0
    before = (tmp_path / "phaseDig.png").read_bytes()
    assert main(["theory", "figures", "--out", str(tmp_path), "--only", "phaseDig"]) == 2
    assert "--force" in capsys.readouterr().err
    assert (tmp_path / "phaseDig.png").read_bytes() == before
    assert main(["theory", "figures", "--out", str(tmp_path), "--only", "phaseDig", "--force"]) == 0
