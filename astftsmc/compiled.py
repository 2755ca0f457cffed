"""The compiled twin of :mod:`astftsmc.step_kernels`: build the C99 sources of
``astftsmc/csrc/`` into a shared library, find it inside an FMU, and call it through
``ctypes`` with the same Python-level signatures as the Python kernels.

Standard library only (``ctypes``, ``hashlib``), so the FMUs that bundle this module
need nothing else. The library's file name carries a hash of the C sources
(``astftsmc_kernels_<hash>.so``), so differently built FMUs never share a file name,
and :func:`load` checks the ABI version and that hash before anything is called.
"""

import ctypes
import hashlib
import os
import platform
import struct
from pathlib import Path

#: Must equal ASTFTSMC_KERNELS_ABI_VERSION in csrc/astftsmc_kernels.h.
ABI_VERSION = 2
CSRC = Path(__file__).resolve().parent / "csrc"
#: Every source, in the order compiled (the header first: it is hashed, not compiled).
SOURCES = ("astftsmc_kernels.h", "sig.c", "integrate.c", "dynamics.c", "observer.c",
           "control.c", "baselines.c", "rigid_body.c", "signals.c", "step_kernels.c",
           "multirotor.c", "mixer.c", "flatness.c", "trajectories.c")
#: Contraction (fma) and fast-math would change the rounding: without them the C
#: kernels repeat the Python kernels' operations exactly.
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math")


class KernelUnavailable(Exception):
    """The compiled kernels cannot be used here; the message is a one-line reason."""


class CompilerError(Exception):
    """No C compiler, or the compilation failed; the message says which and why."""


def source_hash(csrc: Path = CSRC) -> str:
    """12 hex digits of SHA-256 over the names and bytes of the C sources."""
    if Path(csrc) == CSRC and _OWN_HASH:
        return _OWN_HASH[0]
    h = hashlib.sha256()
    for name in SOURCES:
        h.update(name.encode() + b"\0" + (Path(csrc) / name).read_bytes() + b"\0")
    return h.hexdigest()[:12]


# The hash of the sources beside this module, taken when it is imported: a host may
# delete the folder an FMU's modules were imported from while the modules stay in
# use by later FMUs of the same kind (fmpy.simulate_fmu does, see fmus/build.py).
_OWN_HASH = []
try:
    _OWN_HASH.append(source_hash())
except OSError:
    pass


def platform_folder() -> str:
    """The FMI 2.0 binaries folder of this process: linux64, win64, darwin64 ..."""
    bits = 8 * struct.calcsize("P")
    system = platform.system()
    name = {"Linux": "linux", "Windows": "win", "Darwin": "darwin"}.get(system,
                                                                      system.lower())
    return f"{name}{bits}"


def library_suffix() -> str:
    return {"Windows": ".dll", "Darwin": ".dylib"}.get(platform.system(), ".so")


def library_name(csrc: Path = CSRC) -> str:
    return f"astftsmc_kernels_{source_hash(csrc)}{library_suffix()}"


def bundled_library(resources) -> Path:
    """Where an FMU keeps the library: ``binaries/<platform>/`` beside its
    ``resources`` folder (the one pythonfmu passes to the slave)."""
    if not _OWN_HASH:
        raise KernelUnavailable(f"the C sources were not beside {__file__} when it "
                                "was imported: the library's name is unknown")
    return Path(resources).parent / "binaries" / platform_folder() / library_name()


def compile_library(out_dir, cc=None, csrc: Path = CSRC) -> Path:
    """Compile the kernels into ``out_dir``; returns the library's path.

    ``cc`` defaults to the CC environment variable, else ``cc``. Raises
    CompilerError if there is no such compiler or it fails.
    """
    import shlex
    import shutil
    import subprocess
    cc = cc or os.environ.get("CC") or "cc"
    command = shlex.split(cc)
    if not command or shutil.which(command[0]) is None:
        raise CompilerError(f"no C compiler {cc!r} on PATH (set CC to one)")
    csrc = Path(csrc)
    digest = source_hash(csrc)
    out = Path(out_dir) / f"astftsmc_kernels_{digest}{library_suffix()}"
    out.parent.mkdir(parents=True, exist_ok=True)
    args = command + list(CFLAGS) + [f'-DASTFTSMC_KERNELS_SOURCE_HASH="{digest}"',
                                     f"-I{csrc}", "-o", str(out)] \
        + [str(csrc / s) for s in SOURCES if s.endswith(".c")] + ["-lm"]
    try:
        proc = subprocess.run(args, capture_output=True, text=True)
    except OSError as e:
        raise CompilerError(f"{cc!r} could not be run: {e}") from None
    if proc.returncode != 0:
        first = (proc.stderr.strip() or proc.stdout.strip()).splitlines()
        raise CompilerError(f"{cc!r} failed (exit {proc.returncode}): "
                            f"{first[0] if first else 'no message'}")
    return out


_I = ctypes.c_int
#: Sizes fixed by csrc/astftsmc_kernels.h (ASTFTSMC_IO_SIZE, ASTFTSMC_MAX_PARAMETERS,
#: 6 x ASTF_PROFILE_SIZE, 3 x 4): every buffer has one ctypes array type, so the
#: argument types are checked cheaply.
IO_SIZE, MAX_PARAMETERS, PROFILES_SIZE, HARMONICS_SIZE = 64, 24, 6 * 18, 12
#: ASTF_MULTIROTOR_PARAMETERS (astftsmc.multirotor.N_PARAMETERS)
MULTIROTOR_PARAMETERS = 37
#: ASTF_MIXER_TABLE (astftsmc.mixer.TABLE)
MIXER_TABLE = 31
#: step_kernels.POSITION_PARAMETERS
POSITION_PARAMETERS = 10
_IO = ctypes.c_double * IO_SIZE
_PARAMS = ctypes.c_double * MAX_PARAMETERS
_MR_PARAMS = ctypes.c_double * MULTIROTOR_PARAMETERS
_MIXER = ctypes.c_double * MIXER_TABLE
_PROFILES = ctypes.c_double * PROFILES_SIZE
_HARMONICS = ctypes.c_double * HARMONICS_SIZE
#: exported function -> (restype, argtypes). The binding calls the ``*_io`` forms (one
#: block of doubles: with ctypes each argument costs, a pointer about 0.5 us); the
#: others are the C API of the same kernels for C callers.
_API = {
    "astftsmc_kernels_abi_version": (_I, ()),
    "astftsmc_kernels_source_hash": (ctypes.c_char_p, ()),
    "astftsmc_law_state_size": (_I, (_I,)),
    "astftsmc_law_parameter_count": (_I, (_I,)),
    "astftsmc_controller_step_io": (_I, (_I, _PARAMS, _IO)),
    "astftsmc_controller_outputs_io": (_I, (_I, _PARAMS, _IO)),
    "astftsmc_plant_step_io": (_I, (_IO,)),
    "astftsmc_plant_outputs_io": (None, (_IO,)),
    "astftsmc_quaternion_step_io": (None, (_IO,)),
    "astftsmc_quaternion_outputs_io": (None, (_IO,)),
    "astftsmc_multirotor_step_io": (None, (_MR_PARAMS, _IO)),
    "astftsmc_multirotor_outputs_io": (None, (_IO,)),
    "astftsmc_mixer_outputs_io": (None, (_MIXER, _IO)),
    "astftsmc_position_loop_start_io": (None, (_IO,)),
    "astftsmc_position_loop_outputs_io": (None, (_IO,)),
    "astftsmc_position_loop_step_io": (None, (_IO,)),
    "astftsmc_trajectory_outputs_io": (None, None),      # a table of any length
    "astftsmc_disturbance_outputs_io": (None, (_PROFILES, _IO)),
    "astftsmc_reference_outputs_io": (None, (_HARMONICS, _IO)),
    "astftsmc_controller_step": (None, None),
    "astftsmc_controller_outputs": (None, None),
    "astftsmc_plant_step": (None, None),
    "astftsmc_plant_outputs": (None, None),
    "astftsmc_quaternion_step": (None, None),
    "astftsmc_quaternion_outputs": (None, None),
    "astftsmc_multirotor_step": (None, None),
    "astftsmc_multirotor_outputs": (None, None),
    "astftsmc_mixer_outputs": (None, None),
    "astftsmc_position_loop_start": (None, None),
    "astftsmc_position_loop_outputs": (None, None),
    "astftsmc_position_loop_step": (None, None),
    "astftsmc_trajectory_outputs": (None, None),
    "astftsmc_disturbance_outputs": (None, None),
    "astftsmc_reference_outputs": (None, None),
}

_LOADED = {}      # path -> ctypes.CDLL, one per library file and process


def _library(path: Path):
    key = str(path)
    if key not in _LOADED:
        if not path.is_file():
            raise KernelUnavailable(f"no compiled kernel library at {path}")
        try:
            lib = ctypes.CDLL(key)
        except OSError as e:
            raise KernelUnavailable(f"cannot load {path}: "
                                    f"{' '.join(str(e).split())}") from None
        for name, (restype, argtypes) in _API.items():
            try:
                function = getattr(lib, name)
            except AttributeError:
                raise KernelUnavailable(f"{path} lacks the symbol {name}") from None
            if argtypes is not None:
                function.restype, function.argtypes = restype, argtypes
        version = lib.astftsmc_kernels_abi_version()
        if version != ABI_VERSION:
            raise KernelUnavailable(f"{path} has kernel ABI version {version}, "
                                    f"this FMU needs {ABI_VERSION}")
        built_from = lib.astftsmc_kernels_source_hash().decode(errors="replace")
        expected = path.stem.rsplit("_", 1)[-1]
        if built_from != expected:
            raise KernelUnavailable(f"{path} was built from sources {built_from}, "
                                    f"its name says {expected}")
        _LOADED[key] = lib
    return _LOADED[key]


def load(path) -> "CompiledKernels":
    """The compiled kernels of the library at ``path``; raises KernelUnavailable
    (missing, not loadable here: corrupt, another platform or ELF class, a missing
    symbol, another ABI version or sources) with a one-line reason."""
    path = Path(path)
    return CompiledKernels(_library(path), path)


_S = struct.Struct


class CompiledKernels:
    """The kernels of :mod:`astftsmc.step_kernels`, compiled: same arguments, same
    results (tuples of floats). One ``io`` block per instance (one per FMU instance;
    FMI instances need not be thread-safe), filled and read with precompiled
    ``struct`` layouts; flattened parameters are reused while the caller passes the
    same parameter object."""
    name = "compiled"

    def __init__(self, lib, path=None):
        self.lib, self.path = lib, path
        self._io = _IO()
        self._params_array = _PARAMS()
        self._params_of = None               # the caller's tuple now in _params_array
        self._profiles_array, self._profiles_of = _PROFILES(), None
        self._harmonics_array, self._harmonics_of = _HARMONICS(), None
        self._mr_params_array, self._mr_params_of = _MR_PARAMS(), None
        self._mixer_array, self._mixer_of = _MIXER(), None
        self._trajectory_array, self._trajectory_of = None, None
        self._state_size = {law: lib.astftsmc_law_state_size(law) for law in range(4)}
        self._parameter_count = {law: lib.astftsmc_law_parameter_count(law)
                                 for law in range(4)}
        # layouts of the io block, csrc/astftsmc_kernels.h
        self._step_in = {n: _S(f"35d{n}d") for n in set(self._state_size.values())}
        self._step_out = {n: _S(f"{n}d") for n in set(self._state_size.values())}
        self._outputs_in = {n: _S(f"15d{n}d") for n in set(self._state_size.values())}
        self._d6, self._d9, self._d2 = _S("6d"), _S("9d"), _S("2d")
        self._mr_in, self._mr_out, self._mr_outputs_in, self._d23 = \
            _S("32d"), _S("20d"), _S("20d"), _S("23d")
        self._u_held_in = _S("4d")
        self._d4, self._d5 = _S("4d"), _S("5d")
        self._loop_in, self._loop_step_in = _S("34d"), _S("41d")
        self._d10, self._d18 = _S("10d"), _S("18d")
        self._plant_in, self._x6 = _S("22d"), _S("6d")
        self._quat_in, self._quat_out, self._quat_outputs_in = \
            _S("24d"), _S("10d"), _S("10d")
        # The per-step calls go through handles of their own without argument types:
        # this class passes only its own _IO / _PARAMS / ... arrays and int laws, so
        # ctypes' checks would repeat what is already sure (0.4 us of a 1.7 us call),
        # and through PyDLL, which keeps the GIL over a call of microseconds instead
        # of releasing and taking it back. Their int results are the kernels' status.
        fast = ctypes.PyDLL(lib._name, handle=lib._handle)
        self._controller_step = fast.astftsmc_controller_step_io
        self._controller_outputs = fast.astftsmc_controller_outputs_io
        self._plant_step = fast.astftsmc_plant_step_io
        self._plant_outputs = fast.astftsmc_plant_outputs_io
        self._quaternion_step = fast.astftsmc_quaternion_step_io
        self._quaternion_outputs = fast.astftsmc_quaternion_outputs_io
        self._multirotor_step = fast.astftsmc_multirotor_step_io
        self._multirotor_outputs = fast.astftsmc_multirotor_outputs_io
        self._mixer_outputs = fast.astftsmc_mixer_outputs_io
        self._position_start = fast.astftsmc_position_loop_start_io
        self._position_outputs = fast.astftsmc_position_loop_outputs_io
        self._position_step = fast.astftsmc_position_loop_step_io
        self._trajectory_outputs = fast.astftsmc_trajectory_outputs_io
        self._disturbance_outputs = fast.astftsmc_disturbance_outputs_io
        self._reference_outputs = fast.astftsmc_reference_outputs_io

    def _params(self, law, params):
        if params is not self._params_of:
            n = self._parameter_count.get(law, -1)
            if n < 0 or len(params) != n:
                raise ValueError(f"law {law!r} takes {n} parameters, got {len(params)}")
            self._params_array[:n] = params
            self._params_of = params
        return self._params_array

    def _states(self, law, x):
        n = self._state_size.get(law, -1)
        if n < 0 or len(x) != n:
            raise ValueError(f"law {law!r} has {n} states, got {len(x)}")
        return n

    # -- the kernels ----------------------------------------------------------------

    def controller_step(self, law, params, x, last, current, mode, t, t_last, step,
                        internal_step, u_held=None):
        n = self._states(law, x)
        io = self._io
        self._step_in[n].pack_into(io, 0, t, t_last, step, internal_step, mode,
                                   *last, *current, *x)
        if u_held is None:
            io[35 + n] = 0.0
        else:
            self._u_held_in.pack_into(io, (35 + n) * 8, 1.0, *u_held)
        self._controller_step(law, self._params(law, params), io)
        return self._step_out[n].unpack_from(io, 35 * 8)

    def controller_outputs(self, law, params, x, inputs):
        n = self._states(law, x)
        io = self._io
        self._outputs_in[n].pack_into(io, 6 * 8, *inputs, *x)
        self._controller_outputs(law, self._params(law, params), io)
        out = self._d6.unpack_from(io, 0)
        return out[:3], out[3:]

    def plant_step(self, x, u, d1, d2, J, t0, step, internal_step, cos_theta_min):
        io = self._io
        self._plant_in.pack_into(io, 0, t0, step, internal_step, cos_theta_min, *u,
                                 *d1, *d2, *J, *x)
        if self._plant_step(io):
            return x, self._d2.unpack_from(io, 0)
        return self._x6.unpack_from(io, 16 * 8), None

    def plant_outputs(self, x):
        io = self._io
        self._x6.pack_into(io, 9 * 8, *x)
        self._plant_outputs(io)
        return self._d9.unpack_from(io, 0)

    def quaternion_step(self, x, angles, u, d1, d2, J, step, internal_step):
        io = self._io
        self._quat_in.pack_into(io, 0, step, internal_step, *u, *d1, *d2, *J,
                                *angles, *x)
        self._quaternion_step(io)
        out = self._quat_out.unpack_from(io, 14 * 8)
        return out[3:], out[:3]

    def quaternion_outputs(self, x, angles):
        io = self._io
        self._quat_outputs_in.pack_into(io, 9 * 8, *angles, *x)
        self._quaternion_outputs(io)
        return self._d9.unpack_from(io, 0)

    def multirotor_step(self, x, angles, cmd, wind, d2, params, step, internal_step):
        if params is not self._mr_params_of:
            if len(params) != MULTIROTOR_PARAMETERS:
                raise ValueError(f"the multirotor takes {MULTIROTOR_PARAMETERS} "
                                 f"parameters, got {len(params)}")
            self._mr_params_array[:] = params
            self._mr_params_of = params
        io = self._io
        self._mr_in.pack_into(io, 0, step, internal_step, *cmd, *wind, *d2, *angles, *x)
        self._multirotor_step(self._mr_params_array, io)
        out = self._mr_out.unpack_from(io, 12 * 8)
        return out[3:], out[:3]

    def multirotor_outputs(self, x, angles):
        io = self._io
        self._mr_outputs_in.pack_into(io, 23 * 8, *angles, *x)
        self._multirotor_outputs(io)
        return self._d23.unpack_from(io, 0)

    def mixer_outputs(self, table, command):
        if table is not self._mixer_of:
            if len(table) != MIXER_TABLE:
                raise ValueError(f"a mixer table has {MIXER_TABLE} entries, got "
                                 f"{len(table)}")
            self._mixer_array[:] = table
            self._mixer_of = table
        io = self._io
        self._d4.pack_into(io, 0, *command)
        self._mixer_outputs(self._mixer_array, io)
        return self._d5.unpack_from(io, 0)

    def _position_io(self, params, inputs):
        if len(params) != POSITION_PARAMETERS or len(inputs) != 24:
            raise ValueError(f"the position loop takes {POSITION_PARAMETERS} parameters "
                             f"and 24 inputs, got {len(params)} and {len(inputs)}")
        io = self._io
        self._loop_in.pack_into(io, 0, *params, *inputs)
        return io

    def position_loop_start(self, params, inputs):
        io = self._position_io(params, inputs)
        self._position_start(io)
        return self._d4.unpack_from(io, 0)

    def position_loop_outputs(self, params, inputs, x):
        io = self._position_io(params, inputs)
        if x is not None:
            self._d4.pack_into(io, 34 * 8, *x)
        self._position_outputs(io)
        return self._d10.unpack_from(io, 0)

    def position_loop_step(self, params, inputs, x, t, step, internal_step):
        if len(params) != POSITION_PARAMETERS or len(inputs) != 24:
            self._position_io(params, inputs)        # raises, naming the sizes
        io = self._io
        self._loop_step_in.pack_into(io, 0, *params, *inputs, *x, t, step,
                                     internal_step)
        self._position_step(io)
        return self._d4.unpack_from(io, 0)

    def trajectory_outputs(self, table, t):
        if table is not self._trajectory_of:
            self._trajectory_array = (ctypes.c_double * len(table))(*table)
            self._trajectory_of = table
        io = self._io
        io[0] = t
        self._trajectory_outputs(self._trajectory_array, io)
        return self._d18.unpack_from(io, 0)

    def disturbance_outputs(self, t, profiles):
        if profiles is not self._profiles_of:
            flat = []
            for p in profiles:
                schedule = tuple(p.schedule)
                if len(schedule) > 4:
                    raise ValueError("at most 4 amplitude breakpoints")
                flat += [p.offset, p.amplitude, p.omega, p.phase, p.step_time,
                         p.step_height, p.noise_std, p.noise_sample_time,
                         float(p.noise_seed), float(len(schedule))]
                flat += [v for tk in schedule for v in tk] \
                    + [0.0] * (8 - 2 * len(schedule))
            self._profiles_array[:] = flat
            self._profiles_of = profiles
        io = self._io
        io[0] = t
        self._disturbance_outputs(self._profiles_array, io)
        return self._d6.unpack_from(io, 8)

    def reference_outputs(self, t, harmonics):
        if harmonics is not self._harmonics_of:
            self._harmonics_array[:] = [float(v) for h in harmonics for v in h]
            self._harmonics_of = harmonics
        io = self._io
        io[0] = t
        self._reference_outputs(self._harmonics_array, io)
        return self._d9.unpack_from(io, 8)
