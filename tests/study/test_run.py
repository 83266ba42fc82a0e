"""The study verb: rows equal individual flights; every executor gives the same table."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from study_helpers import SMALL, comparable, write_study

import slenderflight as sf
from slenderflight.study import draw_values, load_study, read_table, study, study_from_toml
from slenderflight.study.store import SUMMARY_COLUMNS


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The small study (9 flights) flown serially: its directory and result."""
    root = tmp_path_factory.mktemp("small")
    st = load_study(write_study(root))
    return st, study(st, root / "serial", executor="serial")


def test_a_grid_study_gives_exactly_the_individual_flights(small):
    st, result = small
    assert result.complete and len(result.table) == 9
    assert list(result.table["index"]) == list(range(9))
    for row in result.table.to_dict("records"):
        values = {f: row[f] for f in st.spec.fields}
        traj = sf.simulate(sf.assemble(st.base.with_changes(**values)))
        s = traj.summary()
        assert row["status"] == s["status"] and row["message"] == s["message"]
        for key in SUMMARY_COLUMNS:
            want = s[key]
            assert (pd.isna(row[key]) and want is None) or row[key] == want, key
        for region, seconds in traj.region_times().items():
            assert row[f"time_{region}_s"] == seconds
        assert row["rhs_evaluations"] == s["rhs_evaluations"]
        assert row["slenderflight_version"] == sf.__version__


def test_the_table_reads_back_from_the_store(small):
    _, result = small
    pd.testing.assert_frame_equal(read_table(result.directory), result.table)
    parts = [p.name for p in result.directory.glob("part-*.parquet")]
    sums = [name.replace(".parquet", ".json") for name in parts]  # each part's checksum
    assert sorted(p.name for p in result.directory.iterdir()) == [
        ".slenderflight.lock",
        *sorted(parts + sums),
        "study.json",
    ]


@pytest.mark.parametrize(("executor", "workers"), [("threads", 2), ("processes", 2)])
def test_every_executor_gives_the_same_table(small, tmp_path, executor, workers):
    st, serial = small
    other = study(st, tmp_path / executor, executor=executor, workers=workers)
    pd.testing.assert_frame_equal(comparable(other.table), comparable(serial.table))


def test_dask_local_cluster_gives_the_same_table(small, tmp_path):
    pytest.importorskip("distributed")
    st, serial = small
    other = study(st, tmp_path / "dask", dask_local=2)
    pd.testing.assert_frame_equal(comparable(other.table), comparable(serial.table))


def test_a_running_dask_scheduler_by_its_address(small, tmp_path):
    """``scheduler=ADDRESS`` connects to a running cluster (here in-process workers on
    threads, ``processes=False``) and gives the same table."""
    distributed = pytest.importorskip("distributed")
    st, serial = small
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0"
    ) as cluster:
        other = study(st, tmp_path / "dask", scheduler=cluster.scheduler_address)
    pd.testing.assert_frame_equal(comparable(other.table), comparable(serial.table))


def test_the_grid_axes_are_the_dimensions(small):
    _, result = small
    ds = result.to_xarray()
    assert ds.range_m.dims == ("initial.joint_angle_deg", "initial.launch_angle_deg")
    assert ds.range_m.shape == (3, 3)
    # the one-value axes are fixed settings: scalar coordinates, not dimensions of length 1
    assert float(ds["solver.max_time"]) == 2.0 and float(ds["thrust.force"]) == 3000.0
    row = result.table.iloc[5]  # joint angle 0.0 (1), launch angle 40 (2)
    got = ds.range_m.sel({"initial.joint_angle_deg": 0.0, "initial.launch_angle_deg": 40.0})
    assert float(got.squeeze()) == row["range_m"]


FAILING = """\
study_version = 1
name = "failing"
base = "paper"
base_modes = 0
seed = 2
samples = 8

[[axes]]
field = "solver.max_time"
values = [1.0]

[[draws]]
field = "initial.joint_angle_deg"
distribution = "normal"
mean = 0.0
std = 40.0
"""


def test_failing_flights_are_rows_and_the_study_completes(tmp_path):
    st = study_from_toml(FAILING)
    calls = []
    result = study(
        st, tmp_path / "out", executor="threads", workers=2, progress=lambda *a: calls.append(a)
    )
    table = result.table
    assert result.complete
    angles = table["initial.joint_angle_deg"].abs()
    errors = table[angles > 45.0]
    limits = table[(angles > 30.0) & (angles <= 45.0)]
    flown = table[angles <= 30.0]
    # seed 2 draws all three kinds (checked here, so that a change of the draws shows)
    assert len(errors) and len(limits) and len(flown)
    assert set(errors["status"]) == {"error"}
    assert all(m.startswith("CaseError: invalid change") for m in errors["message"])
    assert errors["range_m"].isna().all() and errors["joint_switches"].isna().all()
    assert set(limits["status"]) == {"limit"}
    assert set(flown["status"]) <= {"impact", "max_time"}
    assert len(result.failed) == len(errors) + len(limits)
    # each row's draw is its index's, whatever ran it (2 threads here)
    for index, angle in zip(table["index"], table["initial.joint_angle_deg"], strict=True):
        assert angle == draw_values(st.spec, index)["initial.joint_angle_deg"]
    assert calls[0] == (0, 0, 8) and calls[-1] == (8, len(result.failed), 8)
    # a resume counts the rows and failures from before
    calls.clear()
    study(st, tmp_path / "out", resume=True, progress=lambda *a: calls.append(a))
    assert calls == [(8, len(result.failed), 8)]
    # the grid dimension and the samples
    ds = result.to_xarray()
    assert ds.status.dims == ("sample",) and ds.status.shape == (8,)
    assert float(ds["solver.max_time"]) == 1.0  # a one-value axis: a scalar coordinate


def test_a_study_directory_is_not_reused_without_resume(small, tmp_path):
    from slenderflight.output import OutputError

    st, result = small
    with pytest.raises(OutputError, match="already holds a study"):
        study(st, result.directory, executor="serial")
    other = study_from_toml(SMALL.replace("seed = 7", "seed = 8"))
    with pytest.raises(OutputError, match="different spec"):
        study(other, result.directory, executor="serial", resume=True)
    # resuming a complete study flies nothing and gives the same table
    again = study(st, result.directory, executor="serial", resume=True)
    pd.testing.assert_frame_equal(again.table, result.table)


def test_bad_arguments(small, tmp_path):
    st, _ = small
    with pytest.raises(ValueError, match="executor must be one of"):
        study(st, tmp_path / "x", executor="mpi")
    with pytest.raises(ValueError, match="workers must be >= 1"):
        study(st, tmp_path / "x", workers=0)
    with pytest.raises(ValueError, match="not both"):
        study(st, tmp_path / "x", scheduler="tcp://nowhere:1", dask_local=2)


def test_histories_at_a_rate(tmp_path):
    text = SMALL.replace("values = [-0.8, 0.0, 0.8]", "values = [0.8]").replace(
        'range = "20:40:10"', "values = [30.0]"
    )
    st = study_from_toml(text + "\n[outputs]\nhistory_rate = 20.0\n")
    row = study(st, tmp_path / "h", executor="serial").table.iloc[0]
    traj = sf.simulate(sf.assemble(st.base.with_changes(**{f: row[f] for f in st.spec.fields})))
    t = np.arange(41) / 20.0  # max_time 2 s at 20 Hz
    assert list(row["history_t_s"]) == list(t)
    assert list(row["history_x_m"]) == list(np.interp(t, traj.t, traj.y[:, 0]))
    joint = np.interp(t, traj.t, traj.y[:, 3] - traj.y[:, 2])
    assert list(row["history_joint_angle_rad"]) == list(joint)
    assert row["history_joint_angle_rad"][0] == pytest.approx(np.radians(0.8), rel=1e-12)


def test_an_exception_in_a_flight_is_a_row(small, tmp_path, monkeypatch):
    """Any exception (here a simulate that raises for one flight) is that flight's row."""
    import slenderflight.study.run as run_module

    st, serial = small
    real = run_module.simulate

    def sometimes(model, **kw):
        if model.case.initial.launch_angle_deg == 30.0 and model.case.initial.joint_angle_deg == 0:
            raise FloatingPointError("deliberate\nfailure")
        return real(model, **kw)

    monkeypatch.setattr(run_module, "simulate", sometimes)
    table = study(st, tmp_path / "x", executor="serial").table
    assert len(table) == 9
    bad = table[table["status"] == "error"]
    assert list(bad["index"]) == [4]
    assert bad["message"].iloc[0] == "FloatingPointError: deliberate failure"
    good = table["status"] != "error"
    pd.testing.assert_frame_equal(
        comparable(table[good]), comparable(serial.table[good]), check_index_type=False
    )


def test_a_store_written_with_every_laws_joint_keys_resumes(small, tmp_path):
    """A study.json whose base case was dumped with every joint law's keys at their
    defaults (as before the laws had their own fields) is the same case: the study resumes
    and flies nothing; a base case that differs in a value is refused."""
    import json
    import shutil

    from slenderflight.output import OutputError

    st, result = small
    copy = tmp_path / "copy"
    shutil.copytree(result.directory, copy)
    meta_path = copy / "study.json"
    meta = json.loads(meta_path.read_text())
    legacy = meta["base_case_toml"].replace(
        "[joint]\n", "[joint]\nrigid = false\nbreakpoints_deg = []\nfriction_moment = 0.0\n"
    )
    assert legacy != meta["base_case_toml"]
    meta_path.write_text(json.dumps({**meta, "base_case_toml": legacy}))
    again = study(st, copy, executor="serial", resume=True)
    pd.testing.assert_frame_equal(again.table, result.table)
    changed = legacy.replace("friction_moment = 0.0", "friction_moment = 1.0")
    meta_path.write_text(json.dumps({**meta, "base_case_toml": changed}))
    with pytest.raises(OutputError, match="different base_case_toml"):
        study(st, copy, executor="serial", resume=True)
