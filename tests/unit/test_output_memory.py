"""trajectory.nc goes to the disk as HDF5 writes it, never whole in memory, with the bytes
xarray writes; a disk that fills up or a Ctrl-C inside HDF5 is one clean error (issue 20).

The peak resident memory of a real large run is measured by benchmarks/output_memory.py;
here only what does not depend on the machine: the Python allocations (tracemalloc, which
numpy's arrays and h5py's buffers report to) against the trajectory's own sizes."""

from __future__ import annotations

import errno
import io
import os
import signal
import subprocess
import sys
import textwrap
import tracemalloc

import numpy as np
import pytest
import xarray as xr

from slenderflight.output import OutputSet, WriteError, write_netcdf
from slenderflight.results import Status, Trajectory

from conftest import make_model, tmpfs


@pytest.fixture(scope="module")
def trajectory() -> Trajectory:
    """A synthetic 200,000-sample trajectory of the two-mode paper model (16 states):
    smooth states, no events; 25.6 MB of samples, a 51 MB trajectory.nc."""
    model = make_model(2)
    nd = model.layout.n_dof
    n = 200_000
    t = np.linspace(0.0, 10.0, n)
    y = np.empty((n, 2 * nd))
    for i in range(2 * nd):
        y[:, i] = 0.01 * np.sin((i + 1) * t)
    y[:, 1] += 100.0  # altitude
    y[:, nd] += 300.0  # downrange speed
    regions = np.where(np.sin(t) > 0.5, 1, 0)[:, None]
    traj = Trajectory(
        model=model, t=t, y=y, regions=regions, events=(), status=Status.MAX_TIME, message="m"
    )
    traj.derived()  # the kernels compiled and xarray imported outside the measurements
    traj.netcdf_bytes()
    return traj


def test_the_netcdf_is_never_whole_in_memory(tmp_path, trajectory):
    """Staging trajectory.nc allocates at most twice the samples' own bytes (the derived
    histories are about as large as the samples). The reference: the file itself is
    larger than that bound (257 bytes a sample against 128), so a file built in memory, as
    before (4.6 times the samples), cannot pass."""
    bound = 2 * trajectory.y.nbytes
    with OutputSet(tmp_path / "o", "run") as out:
        tracemalloc.start()
        try:
            base = tracemalloc.get_traced_memory()[0]
            trajectory.stage(out)
            peak = tracemalloc.get_traced_memory()[1] - base
        finally:
            tracemalloc.stop()
        size = (out.staging / "trajectory.nc").stat().st_size
    assert size > bound > peak, (size, bound, peak)


def _hdf5_content(source) -> list:
    """Everything an HDF5 file holds, object by object in its order: each group's and
    dataset's attributes in their order with their types and values (object references as
    the names they point to), each dataset's type, shape, layout, fill value and bytes. Not
    the object headers' timestamps, which some h5py/HDF5 versions write."""
    import h5py

    def plain(value, f):
        if isinstance(value, h5py.Reference):
            return f[value].name
        if isinstance(value, np.void):
            return tuple(plain(v, f) for v in value.tolist())
        if isinstance(value, np.ndarray):
            if value.dtype.kind in "OV":
                return [value.dtype.descr, [plain(v, f) for v in value.ravel()]]
            return [value.dtype.str, value.shape, value.tobytes()]
        if isinstance(value, tuple):
            return tuple(plain(v, f) for v in value)
        return [type(value).__name__, repr(value)]

    out = []
    with h5py.File(io.BytesIO(source) if isinstance(source, bytes) else source, "r") as f:

        def visit(name, obj):
            item = [name, type(obj).__name__]
            item += [(k, plain(v, f)) for k, v in obj.attrs.items()]
            if isinstance(obj, h5py.Dataset):
                item += [obj.dtype.str, obj.shape, obj.chunks, obj.compression]
                item += [repr(obj.fillvalue), obj[()].tobytes()]
            out.append(item)

        visit("/", f)
        f.visititems(visit)
    return out


def test_the_file_holds_what_xarray_writes(tmp_path, trajectory):
    """The file holds, object by object (every attribute, encoding, value), the in-memory
    NetCDF (Trajectory.netcdf_bytes) and what ``to_netcdf(engine="h5netcdf")`` wrote before
    into trajectory.nc (where this xarray writes h5netcdf to memory: 2025.09 on); and the
    same dataset, with every attribute and encoding, as ``to_netcdf`` writes to a path."""
    path = tmp_path / "trajectory.nc"
    ds = trajectory.to_xarray()
    write_netcdf(ds, path)
    ours = _hdf5_content(path)
    assert ours == _hdf5_content(trajectory.netcdf_bytes())
    try:
        assert ours == _hdf5_content(bytes(ds.to_netcdf(engine="h5netcdf")))
    except ValueError:  # xarray < 2025.09: h5netcdf to bytes is not supported
        pass
    ds.to_netcdf(tmp_path / "by_xarray.nc", engine="h5netcdf")
    with (
        xr.open_dataset(path, engine="h5netcdf") as mine,
        xr.open_dataset(tmp_path / "by_xarray.nc", engine="h5netcdf") as theirs,
    ):
        xr.testing.assert_identical(mine, theirs)
        xr.testing.assert_identical(mine, ds)
        assert list(mine.variables) == list(theirs.variables)
        for name, var in mine.variables.items():
            enc, xarrays = var.encoding, theirs[name].encoding
            assert var.dtype == theirs[name].dtype and enc["dtype"] == xarrays["dtype"]
            assert repr(enc.get("_FillValue")) == repr(xarrays.get("_FillValue"))
            assert enc.get("contiguous") == xarrays.get("contiguous")


def _full_after(monkeypatch, n_bytes: int) -> None:
    """os.pwrite fails with ENOSPC once ``n_bytes`` have been written."""
    real, written = os.pwrite, [0]

    def pwrite(fd, data, offset):
        if written[0] + len(data) > n_bytes:
            raise OSError(errno.ENOSPC, "No space left on device")
        written[0] += len(data)
        return real(fd, data, offset)

    monkeypatch.setattr(os, "pwrite", pwrite)


@pytest.mark.parametrize("n_bytes", [0, 4_000, 3_000_000, 50_000_000])
def test_a_disk_full_inside_hdf5_is_one_clean_error(tmp_path, trajectory, monkeypatch, n_bytes):
    """ENOSPC at any point of HDF5's writes (the superblock, the metadata, a variable, the
    last ones): one WriteError naming the file and the reason, nothing left in the staging
    directory, and HDF5 still sound: the next write in the same process succeeds."""
    ds = trajectory.to_xarray()
    with OutputSet(tmp_path / "o", "run") as out:
        _full_after(monkeypatch, n_bytes)
        with pytest.raises(WriteError, match=r"trajectory\.nc: no space left on the device"):
            out.write_netcdf("trajectory.nc", ds)
        monkeypatch.undo()
        assert not list(out.staging.iterdir())
    write_netcdf(ds, tmp_path / "after.nc")
    with xr.open_dataset(tmp_path / "after.nc", engine="h5netcdf") as after:
        xr.testing.assert_identical(after, ds)


_FULL_DISK = textwrap.dedent(
    """
    import sys
    import numpy as np, xarray as xr
    from slenderflight.output import OutputSet, WriteError
    for n in range(10000, 40000, 250):  # HDF5 itself crashed near 33500 (0.3 MB tmpfs)
        ds = xr.Dataset({f"v{i}": ("t", np.random.rand(n // 10)) for i in range(10)},
                        coords={"t": np.arange(n // 10.0)}, attrs={"a": "x" * 1000})
        with OutputSet(sys.argv[1], "run") as out:
            try:
                out.write_netcdf("trajectory.nc", ds)
                print("fits", n)
            except WriteError as err:
                assert "no space left on the device" in str(err), err
    print("done")
    """
)


def test_a_real_full_disk_never_reaches_hdf5(tmp_path):
    """A 300 kB tmpfs (root only) filled by NetCDF files of growing size: HDF5 writing to
    such a disk itself failed with RuntimeErrors and a segmentation fault at close; through
    write_netcdf every one that does not fit is a WriteError and the process ends well."""
    with tmpfs(tmp_path / "mnt", "300k") as mnt:
        proc = subprocess.run(
            [sys.executable, "-c", _FULL_DISK, str(mnt / "o")], capture_output=True, text=True
        )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1] == "done"
    assert "fits 10000" in proc.stdout and "fits 39750" not in proc.stdout


def test_ctrl_c_inside_hdf5_stops_the_write(tmp_path, trajectory, monkeypatch):
    """A SIGINT while HDF5 writes is held until HDF5 is done (it never raises inside its
    callbacks), skips the writes left, then raises KeyboardInterrupt; no file is left and
    Python's handler is back."""
    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        pytest.skip("SIGINT is not Python's default handler here")
    real, calls = os.pwrite, []

    def pwrite(fd, data, offset):
        calls.append(len(data))
        if len(calls) == 1:
            os.kill(os.getpid(), signal.SIGINT)
        return real(fd, data, offset)

    monkeypatch.setattr(os, "pwrite", pwrite)
    path = tmp_path / "trajectory.nc"
    with pytest.raises(KeyboardInterrupt):
        write_netcdf(trajectory.to_xarray(), path)
    monkeypatch.undo()
    assert len(calls) == 1  # the rest skipped
    assert not path.exists()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_write_netcdf_refuses_an_existing_path(tmp_path, trajectory):
    """A new file only: an existing file, or a symlink, is left as it was."""
    (tmp_path / "x.nc").write_bytes(b"mine")
    (tmp_path / "link.nc").symlink_to(tmp_path / "elsewhere")
    ds = xr.Dataset({"a": ("t", np.arange(3.0))})
    for name in ("x.nc", "link.nc"):
        with pytest.raises(FileExistsError):
            write_netcdf(ds, tmp_path / name)
    assert (tmp_path / "x.nc").read_bytes() == b"mine"
    assert not (tmp_path / "elsewhere").exists()
    buffer = io.BytesIO()
    write_netcdf(ds, buffer)
    assert buffer.getvalue().startswith(b"\x89HDF\r\n\x1a\n")


def test_dask_backed_data_is_written_not_its_fill_values(tmp_path):
    """Reference: the same Dataset in memory. A chunked (Dask) variable is computed before
    HDF5 writes it (xarray's dump_to_store only queues such data for a writer that
    write_netcdf never syncs, which left fill values in the file)."""
    ds = xr.Dataset(
        {"x": ("time", np.linspace(0.0, 1.0, 1000))}, coords={"time": np.arange(1000.0)}
    )
    write_netcdf(ds.chunk({"time": 100}), tmp_path / "chunked.nc")
    with xr.open_dataset(tmp_path / "chunked.nc", engine="h5netcdf") as back:
        np.testing.assert_array_equal(back["x"].values, ds["x"].values)
