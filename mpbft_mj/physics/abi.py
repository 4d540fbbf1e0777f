"""Where the compiled callbacks find their data in the ``mjData`` MuJoCo hands them.

MuJoCo calls ``mjcb_control`` and ``mjcb_passive`` with two addresses, ``mjModel*`` and
``mjData*``. The callbacks read two fields of ``mjData`` directly: ``time`` (a double) and the
``userdata`` pointer. Their byte offsets in the struct are found once per process on a fresh
``MjData`` (writing known values through the bindings and finding them in the struct's memory),
then checked against the bindings on two more ``MjData`` objects; a MuJoCo whose layout does not
match is refused with one line (:class:`~mpbft_mj.errors.CompiledLawsError`), never read wrongly.
Everything else the callbacks reach through ``userdata``: its slot 0 holds :data:`MAGIC` and
slot 1 the address of the flight's block (an int64 array of addresses and sizes, see
:mod:`mpbft_mj.physics.plant`), which Python fills with the addresses the bindings report for
each array. Each ``MjData`` carries its own block, so the callbacks are reentrant: any number of
``MjData``, in any number of threads, fly the same compiled code.

A ``userdata`` whose magic is not there (another model's data, or a data MuJoCo reset after a
divergence, which zeroes it) makes both callbacks return at once.
"""

from __future__ import annotations

import ctypes
import functools
import struct
from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import CompiledLawsError

#: ``userdata[0]`` of a flight's data ("MPBFTv1" in its low bytes), read as an int64
MAGIC = 0x3176544642504D
#: userdata slots the package uses: the magic and the block's address
USERDATA_SLOTS = 2


@dataclass(frozen=True)
class DataLayout:
    """Byte offsets, in ``mjData``, of the two fields the callbacks read."""

    time: int
    userdata: int


def _scan(base: int, value: bytes, stop: int, piece: int = 256) -> int:
    """The first 8-byte-aligned offset below ``stop`` where ``value`` (8 bytes) lies, or -1. Read
    in pieces of ``piece`` bytes and searched, so the read ends at most one piece past the field
    found (always inside the struct: more fields follow both)."""
    for start in range(0, stop, piece):
        memory = ctypes.string_at(base + start, min(piece, stop - start))
        for off in range(0, len(memory) - 7, 8):
            if memory[off:off + 8] == value:
                return start + off
    return -1


@functools.lru_cache(maxsize=1)
def data_layout() -> DataLayout:
    """The offsets of ``time`` and the ``userdata`` pointer in this MuJoCo's ``mjData``, checked.

    The scan reads only memory inside the struct: ``userdata`` is a field of it, so the scan
    stops where it is found; ``time`` lies before it (MuJoCo's field order)."""
    spec = mujoco.MjSpec()
    spec.nuserdata = USERDATA_SLOTS
    spec.worldbody.add_body().add_freejoint()
    spec.body("world").first_body().add_geom(size=[0.1, 0.1, 0.1])
    model = spec.compile()
    probe = mujoco.MjData(model)
    want = struct.pack("<Q", probe.userdata.ctypes.data)
    # the pointer cannot lie further in than the whole struct's fixed part (about 161 kB in 4.0.1)
    ud = _scan(probe._address, want, 1 << 20)
    if ud < 0:
        raise CompiledLawsError(f"mujoco {mujoco.__version__}: the userdata pointer was not found in mjData")
    probe.time = 1234567.890625  # exactly representable; a double no other field of a fresh data holds
    t = _scan(probe._address, struct.pack("<d", probe.time), ud)
    layout = DataLayout(time=t, userdata=ud)
    if t < 0 or not all(_agrees(layout, mujoco.MjData(model)) for _ in range(2)):
        raise CompiledLawsError(
            f"mujoco {mujoco.__version__}: its mjData layout does not match what the compiled flight laws read (time at "
            f"byte {t}, userdata at {ud}); this mpbft-mj runs with mujoco 4.0.x")
    return layout


def _agrees(layout: DataLayout, data: mujoco.MjData) -> bool:
    """Whether ``data``'s struct holds its own ``userdata`` address and ``time`` at the offsets."""
    if ctypes.c_uint64.from_address(data._address + layout.userdata).value != data.userdata.ctypes.data:
        return False
    data.time = 0.3125
    ok = ctypes.c_double.from_address(data._address + layout.time).value == 0.3125
    data.time = 0.0
    return ok


@functools.lru_cache(maxsize=None)
def _library() -> ctypes.CDLL:
    """The MuJoCo library the bindings loaded (the same file: the same process-wide callbacks)."""
    from pathlib import Path

    folder = Path(mujoco.__file__).parent
    found = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib")) + sorted(folder.glob("mujoco.dll"))
    if not found:
        raise CompiledLawsError(f"mujoco {mujoco.__version__}: its library was not found beside the bindings in {folder}")
    return ctypes.CDLL(str(found[0]))


def function_address(name: str) -> int:
    """The address of MuJoCo's API function ``name`` (``void f(const mjModel*, mjData*)``), for
    the compiled laws to call."""
    try:
        return ctypes.cast(getattr(_library(), name), ctypes.c_void_p).value or 0
    except AttributeError:
        raise CompiledLawsError(f"mujoco {mujoco.__version__}: its library has no {name}") from None


def set_callbacks(passive_address: int, control_address: int) -> None:
    """Point MuJoCo's global ``mjcb_passive`` and ``mjcb_control`` at compiled functions (0: none).

    Written straight into the library's globals: the bindings' own ``set_mjcb_*`` would put their
    trampoline in between, which reads the clock at every call (a sixth of a flight's time,
    measured with ``perf``). :func:`check_callback_path` proves once that the library found is the
    one the bindings step."""
    lib = _library()
    ctypes.c_void_p.in_dll(lib, "mjcb_passive").value = passive_address or None
    ctypes.c_void_p.in_dll(lib, "mjcb_control").value = control_address or None


def timer(address: int | None = None) -> int:
    """MuJoCo's ``mjcb_time`` (the clock its per-stage profiler reads, ``mjData.timer``): the
    bindings set one that reads the steady clock at every stage of every evaluation, a sixth of a
    flight's time here. Returns the address it held; with ``address`` (0: none) sets it."""
    slot = ctypes.c_void_p.in_dll(_library(), "mjcb_time")
    held = slot.value or 0
    if address is not None:
        slot.value = address or None
    return held


def callbacks_set() -> tuple[int, int]:
    """The addresses MuJoCo's ``mjcb_passive`` and ``mjcb_control`` hold now (0: none)."""
    lib = _library()
    return (ctypes.c_void_p.in_dll(lib, "mjcb_passive").value or 0,
            ctypes.c_void_p.in_dll(lib, "mjcb_control").value or 0)


def attach(data: mujoco.MjData, block: np.ndarray) -> None:
    """Point ``data``'s userdata at ``block`` (an int64 array, kept alive by the caller): from
    now on the compiled callbacks fly this data with that block."""
    if data.userdata.shape[0] < USERDATA_SLOTS:
        raise CompiledLawsError(f"the model has {data.userdata.shape[0]} userdata slots; the compiled laws need "
                                f"{USERDATA_SLOTS} (<size nuserdata=\"{USERDATA_SLOTS}\"/>)")
    slots = data.userdata.view(np.int64)
    slots[1] = block.ctypes.data
    slots[0] = MAGIC


def detach(data: mujoco.MjData) -> None:
    """The callbacks leave ``data`` alone again."""
    data.userdata.view(np.int64)[:USERDATA_SLOTS] = 0
