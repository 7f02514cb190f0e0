"""pipeline.validate end to end: the paper's sensitivity analysis into a temporary folder."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir

from pipeline.analysis import validation as validate

CONF = str(Path(__file__).resolve().parents[1] / "conf")


def config(*overrides):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose(config_name="validate", overrides=list(overrides))


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("validation") / "validation"
    validate.run(config(f"output_dir={out}"), progress=False)
    return out, pd.read_parquet(out / "sensitivity.parquet")


def test_outputs_and_columns(result):
    out, table = result
    assert set(validate.COLUMNS) <= set(table.columns)
    assert {p.name for p in out.glob("*.png")} >= {f"sensitivity_{p}.png" for p in
                                                   ("k_su_npm", "rho_su_kgm3", "rho_ba_kgm3", "k_s1_npm", "m_car_body_kg")}
    assert (out / "report.md").exists()
    # 5 parameters x 5 values x 6 heights per method
    assert (table.diameter_method == "eq7").sum() == 150
    assert table.parameter.map(type).eq(str).all() and table.flag.map(type).eq(str).all()
    np.testing.assert_allclose(table.ratio, table.f1_hz / table.fsim_hz)


def test_paper_findings_from_the_model(result):
    out, table = result
    paper = table[table.diameter_method == "eq7"]
    nominal = paper[(paper.parameter == "k_su_npm") & np.isclose(paper.value, 2.57e8) & (paper.h_su_m == 3.0)]
    assert len(nominal) == 1 and abs(nominal.ratio.iloc[0] - 1) < 0.05
    assert nominal.theta_m.iloc[0] == pytest.approx(1.075, rel=0.01)
    assert (paper[paper.h_su_m == 2.0].ratio > 1.05).all()
    car = paper[paper.parameter == "m_car_body_kg"].groupby("h_su_m").ratio.agg(np.ptp)
    assert car.max() < 1e-3
    stiff = paper[(paper.parameter == "k_s1_npm") & (paper.value == 7.2e6) & (paper.h_su_m == 6.0)]
    assert stiff.flag.iloc[0] == "local_resonance"
    report = (out / "report.md").read_text()
    assert f"{nominal.fsim_hz.iloc[0]:.2f} Hz" in report  # numbers come from the table


def test_calibrated_mbs_diameter_within_half_percent(result):
    _, table = result
    mbs = table[(table.diameter_method == "mbs") & (table.flag == "")]
    assert len(mbs) > 100
    assert ((mbs.ratio - 1).abs() < 0.005).all()
    eq7 = table[(table.diameter_method == "eq7") & (table.flag == "")]
    assert (eq7.ratio - 1).abs().median() > (mbs.ratio - 1).abs().median()


@pytest.mark.parametrize("override, match", [
    ("methods=[eq7,magic]", r"methods\[1\] = 'magic'"),
    ("heights_m=[0.0,3.0]", "heights_m"),
    ("sensitivity.k_su_npm.values=[-1.0]", "subgrade_stiffness_npm"),
    ("infrastructure.poisson_ratio=0.7", "poisson_ratio"),
])
def test_bad_config_fails_before_work(tmp_path, override, match):
    with pytest.raises(ValueError, match=match):
        validate.run(config(f"output_dir={tmp_path / 'v'}", override), progress=False)
    assert not (tmp_path / "v").exists()
