"""crane_twin.model.kernels: the ahead-of-time module runs the JIT's kernels bit for bit, never on arguments it
was not built for, never stale, and a fresh process that finds it imports no numba."""
import json
import os
import subprocess
import sys

import numba
import numpy as np
import pytest

from crane_twin.model import aot, kernels
from crane_twin.model.parameters import load_parameters
from crane_twin.model.simulator import simulate
from crane_twin.nodes.pipeline import TwinStream


@pytest.fixture(scope="module")
def compiled():
    """The compiled module, built here if the venv step did not (a machine without a C compiler skips)."""
    kernels.reset()
    if kernels.backend() != "aot":
        try:
            aot.build()
        except RuntimeError as exc:
            pytest.skip(f"no ahead-of-time kernels on this machine: {exc}")
        kernels.reset()
    assert kernels.backend() == "aot"
    return kernels._compiled()


def _run(case, seconds):
    result = simulate(load_parameters(), case, duration_s=seconds)
    arrays = {k: v for k, v in vars(result).items() if isinstance(v, np.ndarray)}
    for field in ("acceleration", "angular_velocity", "orientation"):
        arrays.update({f"{field}/{loc}": v for loc, v in getattr(result, field).items()})
    timings = ("setup_s", "wall_s", "cpu_s", "real_time_factor", "real_time_factor_cpu")
    arrays.update({f"stats/{k}": np.asarray(v) for k, v in result.stats.items() if k not in timings})
    return arrays


@pytest.mark.parametrize("case", ["D1-F2-d20-F", "D0-F1-d0-E"])
def test_simulate_is_bit_identical_to_the_jit(compiled, case):
    # 4 s: the drives hold until 2 s, then lift and slew, so sticking and sliding friction both run
    before = dict(kernels.jit_calls())
    fast = _run(case, 4.0)
    assert kernels.jit_calls() == before, "a run's call fell back to the JIT: the module lacks a signature"
    with kernels.forced_jit():
        assert kernels.backend() == "jit"
        slow = _run(case, 4.0)
    assert kernels.backend() == "aot"
    assert fast.keys() == slow.keys() and len(fast) > 20
    for key in fast:
        np.testing.assert_array_equal(fast[key], slow[key], err_msg=key)


def test_the_nodes_short_blocks_use_compiled_signatures_and_match_the_jit(compiled):
    def stream_blocks():
        stream = TwinStream(load_parameters(), "D1-F2-d20-F")
        blocks = [stream.advance(n) for n in (40, 1, 7, 40, 100)]
        return np.concatenate([np.concatenate([b.acceleration[loc] for loc in sorted(b.acceleration)], axis=1)
                               for b in blocks]), np.concatenate([b.q for b in blocks])
    before = dict(kernels.jit_calls())
    fast = stream_blocks()
    assert kernels.jit_calls() == before
    with kernels.forced_jit():
        slow = stream_blocks()
    for a, b in zip(fast, slow):
        np.testing.assert_array_equal(a, b)


def test_an_argument_layout_the_module_lacks_goes_to_the_jit(compiled):
    rng = np.random.default_rng(7)
    sos = np.ascontiguousarray(rng.normal(size=(2, 6)) * 0.1)
    sos[:, 3] = 1.0
    base = rng.normal(size=(50, 6))
    x = base[:, ::2]  # strided: numba layout "A", which no compiled signature has
    assert not x.flags.c_contiguous

    def run(fn, x):
        z0, z1, out, cur = np.zeros((2, 3)), np.zeros((2, 3)), np.empty((10, 3)), np.empty(3)
        fn(sos, x, z0, z1, 4, 5, out, cur)
        return out, z0, z1

    calls = kernels.jit_calls().get("sos_decimate", 0)
    through_facade = run(kernels.sos_decimate, x)
    assert kernels.jit_calls().get("sos_decimate", 0) == calls + 1
    reference = run(kernels.jit_function("sos_decimate"), np.ascontiguousarray(x))
    for a, b in zip(through_facade, reference):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("value", [
    np.zeros(3), np.zeros((3, 4)), np.zeros((3, 4), order="F"), np.zeros((1, 4)), np.zeros((4, 1), order="F"),
    np.zeros((4, 6))[:, ::2], np.zeros(0), np.zeros((0, 3)), np.zeros((2, 3, 3)), np.zeros(3, dtype=np.int64),
    np.zeros(3, dtype=np.float32), np.zeros(3, dtype=bool), np.frombuffer(bytes(24)),
    (np.zeros(2), np.zeros((2, 2))), (np.zeros(2), np.zeros(2)), (), 1.5, 3, True, np.float64(2.0), np.int64(3),
    np.zeros(9, dtype=np.uint8)[1:].view(np.float64),
], ids=lambda v: type(v).__name__)
def test_type_key_is_numbas_typeof(value):
    # the dispatch is only safe if our key of a value is the manifest's key of numba's type for it
    expected = aot.numba_type_key(numba.typeof(value))
    if isinstance(value, np.ndarray) and not value.flags.aligned:
        # numba types an unaligned array as aligned; ours says so, which sends it to the JIT
        expected = expected[:2] + (expected[2] & ~kernels.ALIGNED,)
    assert kernels.type_key(value) == expected
    assert kernels.decode_key(json.loads(json.dumps(kernels.encode_key(expected)))) == expected


def test_another_source_is_another_fingerprint(tmp_path, monkeypatch):
    original = kernels.fingerprint()
    edited = tmp_path / "_decimate_kernel.py"
    edited.write_bytes(kernels.source_path("crane_twin.model._decimate_kernel").read_bytes() + b"\n# edited\n")
    real = kernels.source_path
    monkeypatch.setattr(kernels, "source_path", lambda m: edited if m.endswith("_decimate_kernel") else real(m))
    kernels.fingerprint.cache_clear()
    try:
        assert kernels.fingerprint() != original
        assert original not in kernels.module_paths()[0].name
    finally:
        monkeypatch.undo()
        kernels.fingerprint.cache_clear()
    assert kernels.fingerprint() == original


@pytest.mark.parametrize("damage", ["truncated", "one byte flipped", "manifest of another build", "not json",
                                    "no module", "null", "a list", "no exports", "an export the module lacks"])
def test_a_damaged_or_foreign_module_is_not_used(compiled, tmp_path, monkeypatch, damage):
    module, manifest, _ = compiled
    path = tmp_path / kernels.module_paths()[0].name
    manifest_path = path.with_name(path.name.split(".")[0] + ".json")
    good = dict(manifest)
    if damage == "truncated":
        path.write_bytes(open(module.__file__, "rb").read()[:4096])
        manifest_path.write_text(json.dumps(good))
    elif damage == "one byte flipped":
        data = bytearray(open(module.__file__, "rb").read())
        data[len(data) // 2] ^= 0x40
        path.write_bytes(bytes(data))
        manifest_path.write_text(json.dumps(good))
    elif damage == "manifest of another build":
        path.write_bytes(open(module.__file__, "rb").read())
        manifest_path.write_text(json.dumps(dict(good, fingerprint="0" * 16)))
    elif damage == "not json":
        path.write_bytes(open(module.__file__, "rb").read())
        manifest_path.write_bytes(b"\xff{" * 100)
    elif damage == "no module":
        manifest_path.write_text(json.dumps(good))
    else:  # valid JSON of the wrong shape, beside the right module
        path.write_bytes(open(module.__file__, "rb").read())
        exports = [dict(e) for e in good["exports"]]
        exports[0]["export"] = "no_such_export"
        manifest_path.write_text({"null": "null", "a list": "[]",
                                  "no exports": json.dumps({k: v for k, v in good.items() if k != "exports"}),
                                  "an export the module lacks": json.dumps(dict(good, exports=exports))}[damage])
    monkeypatch.setattr(kernels, "module_paths", lambda: [path])
    kernels.reset()
    try:
        assert kernels.backend() == "jit"
        assert kernels.advance_block is kernels.jit_function("advance_block")
    finally:
        monkeypatch.undo()
        kernels.reset()
    assert kernels.backend() == "aot"


def test_a_fresh_process_runs_without_numba(compiled, tmp_path):
    code = ("import sys; from crane_twin.cli import main; rc = main(['simulate', '--duration', '0.05', '--quiet', "
            f"'--out', {str(tmp_path / 'sim')!r}]); "
            "from crane_twin.model import kernels; "
            "print(rc, kernels.backend(), 'numba' in sys.modules, 'llvmlite' in sys.modules)")
    env = dict(os.environ)
    env.pop("CRANE_TWIN_KERNELS", None)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-4:] == ["0", "aot", "False", "False"], out.stdout + out.stderr
    assert "compiling" not in out.stderr


def test_no_compile_is_announced_when_the_module_is_there(compiled):
    import io

    from crane_twin.model import precompile

    stream = io.StringIO()
    assert not precompile.announce_compile(stream) and stream.getvalue() == ""


def test_a_machine_without_a_c_compiler_gets_one_line_and_the_jit(tmp_path):
    # CC names the compiler distutils uses; pycc refuses before compiling anything, so this is quick
    env = dict(os.environ, CC=str(tmp_path / "no-such-cc"), CRANE_TWIN_KERNELS="jit",
               CRANE_TWIN_CACHE_DIR=str(tmp_path / "cache"))
    before = sorted(p.name for p in kernels.module_paths()[0].parent.iterdir())
    out = subprocess.run([sys.executable, "-m", "crane_twin.model.precompile"], capture_output=True, text=True,
                         env=env, timeout=600)
    assert out.returncode == 0, out.stderr
    lines = [ln for ln in out.stderr.splitlines() if "ahead-of-time" in ln]
    assert lines[-1].startswith("no ahead-of-time kernels: compiling the kernels module failed (RuntimeError: "), \
        out.stderr
    assert "Traceback" not in out.stderr and lines[-1].endswith("(~0.8 s more start-up)")
    assert sorted(p.name for p in kernels.module_paths()[0].parent.iterdir()) == before


def test_a_zero_divisor_gives_what_the_jit_gives(compiled):
    # pycc's default flags use Python's error model (ZeroDivisionError); the kernels are written for
    # numpy's (inf/nan), which the build restores. A zero Stribeck velocity divides by zero in the
    # friction law; parameter validation forbids it, so it is built here by hand.
    from crane_twin.model.simulator import Simulator, _initial_guess

    sim = Simulator(load_parameters(), "D1-F2-d20-F")
    a = sim.arrays
    fric = a.fric.copy()
    fric[:, 6] = 0.0
    q = _initial_guess(a, sim.trajectory.positions[0])
    qd = np.zeros(19)
    qd[6:13] = 0.01

    def accelerations():
        qdd = np.full(19, -1.0)
        ok = kernels.dynamics(q, qd, np.zeros(7), 0.0, np.zeros(7), np.zeros(7), a.bodies, a.lengths, a.bsup,
                              a.ssup, a.drv, fric, a.misc, np.zeros(19), qdd, kernels.make_work())
        return ok, qdd

    with np.errstate(all="ignore"):
        fast = accelerations()
        with kernels.forced_jit():
            slow = accelerations()
    assert fast[0] == slow[0]
    np.testing.assert_array_equal(fast[1], slow[1])


def test_export_names_are_hashes_of_their_signatures(compiled):
    import hashlib

    exports = compiled[1]["exports"]
    names = [e["export"] for e in exports]
    assert len(set(names)) == len(names)
    for e in exports:
        digest = hashlib.sha256(f"{e['kernel']}{e['signature']}".encode()).hexdigest()[:12]
        assert e["export"] == f"{e['kernel'].lstrip('_')}__{digest}"


def test_the_cpu_identity_ignores_the_clock_and_the_other_cores(tmp_path):
    block = ("processor\t: {n}\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC\ncpu MHz\t\t: {mhz}\n"
             "flags\t\t: fpu sse2 avx2 " + "x" * 1500 + "\nbogomips\t: 4000\n")
    texts = ["\n".join(block.format(n=n, mhz=mhz) for n in range(64)) for mhz in ("800.000", "3400.125")]
    paths = []
    for k, text in enumerate(texts):
        paths.append(tmp_path / f"cpuinfo{k}")
        paths[-1].write_text(text)
    identities = {kernels._cpu_identity(p) for p in paths}
    assert len(identities) == 1 and "avx2" in identities.pop()
    other = tmp_path / "other"
    other.write_text(texts[0].replace("avx2", "avx512f"))
    assert kernels._cpu_identity(other) != kernels._cpu_identity(paths[0])
