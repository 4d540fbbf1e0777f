"""MuJoCo's two callbacks, compiled, one shell for both vehicle kinds: which evaluation of a step
acts, the loop over a batch's vehicles, and the order of a control sample (inside the step's first
evaluation, or just before the step when the loop calls ``mjcb_control`` with ``BLOCK.before``
set: :func:`before_sample`). A kind's own laws
(:mod:`.planar`'s or :mod:`.six`'s ``passive_vehicle``, ``measure``, ``command`` and ``park``) are
the arguments of the shell's functions (inlined, so each build calls them directly).

:func:`compiled` builds one kind's ``(passive, control)`` pair for a MuJoCo ``mjData`` layout: the
kind and the layout's offsets are constants of the compiled code, and the branch on the kind is
pruned when it compiles, so a build holds one kind's laws and compiles only those. Numba caches
each build on disk (the constants are integers; a function closed over, or passed as a runtime
value, would make the build uncacheable).
"""

from __future__ import annotations

import functools

from numba import cfunc, types

from ..compiled import build_once, call_model_data, f64, law
from . import planar, six
from .contact import feet_contact
from .mass import remass
from .plant import BLOCK, KIND_PLANAR, KIND_SIX, VS, header, stage_of, vs_of

#: the C signature of both callbacks: ``void (const mjModel*, mjData*)``, the pointers as integers
SIGNATURE = types.void(types.intp, types.intp)
#: how both callbacks are compiled (``numba.cfunc``'s options)
OPTIONS = {"cache": True, "error_model": "numpy"}
#: the vehicle kinds by name, as the block knows them (``BLOCK.kind``)
KINDS = {"planar": KIND_PLANAR, "six": KIND_SIX}


#: the argument types with which :func:`sample_all` calls a kind's ``command``: the block, the
#: vehicle's index, the sample's index, its time (s) (the one signature it is compiled for)
COMMAND_ARGS = (types.int64[::1], types.int64, types.int64, types.float64)


@functools.lru_cache(maxsize=None)
def compiled(kind: str, time_offset: int, userdata_offset: int) -> tuple:
    """The compiled ``(passive, control)`` callbacks of ``kind`` (``"planar"`` or ``"six"``) for
    this MuJoCo's ``mjData`` layout (:func:`mpbft_mj.physics.abi.data_layout`), the same objects
    for every flight; compiled the first time in two processes at once
    (:func:`mpbft_mj.compiled.build_once`), then loaded from the cache.

    The control callback holds about twice the passive's laws (here 16 s of compiling against
    7.5 s for the planar kind, 20 s against 6.5 s for the 6-DOF), so the passive's process first
    compiles the kind's ``command`` (:data:`COMMAND_ARGS`), which the control's process reaches
    last and then loads from the cache, while the passive's process loads the step start that the
    control's process compiled first: both then take about 10 s. The code is the same either way;
    only who compiles which law first changes."""
    code = KINDS[kind]
    command = six.command if code == KIND_SIX else planar.command
    jobs = (lambda: make_passive(code, time_offset, userdata_offset),
            lambda: make_control(code, time_offset, userdata_offset))
    return build_once(kind, jobs, ahead=(lambda: command.compile(COMMAND_ARGS), None))


def make_passive(kind: int, time_offset: int, userdata_offset: int):
    """MuJoCo's ``mjcb_passive`` for ``kind`` and this layout (:func:`passive_all`)."""
    code, t_off, ud_off = kind, time_offset, userdata_offset

    @cfunc(SIGNATURE, **OPTIONS)
    def passive(m, d):
        blk, t_stage = header(d, ud_off), f64(d + t_off, 1)[0]
        if code == KIND_SIX:  # a constant: the other kind's branch is pruned before it compiles
            passive_all(blk, t_stage, six.passive_vehicle)
        else:
            passive_all(blk, t_stage, planar.passive_vehicle)

    return passive


def make_control(kind: int, time_offset: int, userdata_offset: int):
    """MuJoCo's ``mjcb_control`` for ``kind`` and this layout (:func:`control_all`)."""
    code, t_off, ud_off = kind, time_offset, userdata_offset

    @cfunc(SIGNATURE, **OPTIONS)
    def control(m, d):
        blk, t_stage = header(d, ud_off), f64(d + t_off, 1)[0]
        if code == KIND_SIX:
            control_all(m, d, blk, t_stage, six.step_start, six.measure, six.command, six.park)
        else:
            control_all(m, d, blk, t_stage, planar.step_start, planar.measure, planar.command, planar.park)

    return control


@law(inline="always")
def passive_all(blk, t_stage, passive_vehicle):
    """``mjcb_passive``: every flying vehicle's passive forces at this evaluation, at time
    ``t_stage`` (s). ``passive_vehicle(blk, i, stage, t_stage)``: the kind's forces on vehicle
    ``i``, where ``stage`` 0 is a step's first evaluation and -1 an evaluation done again
    (:func:`~.mass.remass`: forces only)."""
    if blk.shape[0] == 0:
        return
    stage = -1 if blk[BLOCK.repeat] != 0 else stage_of(blk)
    if stage == 0 and blk[BLOCK.sampled_step] == blk[BLOCK.step] + 1:
        stage = -2  # the step's start and sample were taken before it (before_sample)
    vs = vs_of(blk)
    for i in range(blk[BLOCK.n]):
        if vs[i, VS.active] != 0.0:
            if stage == -2 and vs[i, VS.feet_due] != 0.0:
                vs[i, VS.feet_due] = 0.0
                feet_contact(blk, i, True)
            passive_vehicle(blk, i, stage, t_stage)


@law(inline="always")
def control_all(m, d, blk, t_stage, step_start, measure, command, park):
    """``mjcb_control``: at the first evaluation of a control sample's step, sample every vehicle
    (:func:`sample_all`), then have the evaluation's mass-dependent stages done again if a burning
    vehicle's mass was set (:func:`~.mass.remass`). Every other evaluation holds the command.
    Called by the loop with ``BLOCK.before`` set: the coming step's sample, taken before it
    (:func:`before_sample`; ``step_start(blk, i, t_stage)``: the kind's step start)."""
    if blk.shape[0] == 0:
        return
    if blk[BLOCK.before] != 0:
        before_sample(m, d, blk, t_stage, step_start, measure, command, park)
        return
    if blk[BLOCK.cur_stage] != 0:
        return
    step, sub = blk[BLOCK.step], blk[BLOCK.substeps]
    if step % sub != 0 or step // sub >= blk[BLOCK.n_samples] or blk[BLOCK.sampled_step] == step + 1:
        return
    sample_all(blk, step // sub, t_stage, measure, command, park)
    remass(blk, m, d)


@law(inline="always")
def before_sample(m, d, blk, t_stage, step_start, measure, command, park):
    """The control sample of the coming step (``next_step``, at ``t_stage``), taken before MuJoCo
    steps it (the loop calls ``mjcb_control`` so, with ``blk[BLOCK.before]`` set; see
    :meth:`mpbft_mj.physics.batch.Batch.step`): the bodies' poses at the step's start (MuJoCo's
    ``mj_kinematics``), every flying vehicle's step start (``step_start(blk, i, t_stage)``: the
    air, the disturbance, the contact watch), then the sample (:func:`sample_all`), so the burning
    bodies carry their new mass into the step's first evaluation, which then needs no second pass
    (:func:`~.mass.remass`). The same bits as :func:`control_all`'s sample inside the step: a first
    contact found here puts the feet into that evaluation's contact detection only when a body's
    mass was set (as the second pass did), else from the step's second evaluation on (``feet_due``,
    switched by :func:`passive_all`)."""
    blk[BLOCK.before] = 0
    step, sub = blk[BLOCK.next_step], blk[BLOCK.substeps]
    if step % sub != 0 or step // sub >= blk[BLOCK.n_samples]:
        return
    call_model_data(blk[BLOCK.fn_kinematics], m, d)
    blk[BLOCK.step] = step
    vs = vs_of(blk)
    for i in range(blk[BLOCK.n]):
        if vs[i, VS.active] != 0.0:
            touched = vs[i, VS.touched]
            step_start(blk, i, t_stage)
            vs[i, VS.feet_due] = 1.0 if vs[i, VS.touched] != touched else 0.0
    blk[BLOCK.before] = 1  # the kinds' commands leave the first evaluation's forces to it
    sample_all(blk, step // sub, t_stage, measure, command, park)
    blk[BLOCK.before] = 0
    massed = blk[BLOCK.remass] != 0
    blk[BLOCK.remass] = 0
    for i in range(blk[BLOCK.n]):
        if vs[i, VS.feet_due] != 0.0:
            if massed or vs[i, VS.active] == 0.0:
                vs[i, VS.feet_due] = 0.0
            else:
                feet_contact(blk, i, False)
    blk[BLOCK.sampled_step] = step + 1


@law(inline="always")
def sample_all(blk, k, t_stage, measure, command, park):
    """Sample ``k`` of every vehicle of the block: a stopped one parked (``park(blk, i)``), a
    flying one measured (``measure(blk, i, k)``, False when it stops there) unless Python measured
    it already (:func:`mpbft_mj.physics.plant.pre_sample_all`), then commanded
    (``command(blk, i, k, t_stage)``, True when it set a burning body's mass)."""
    vs = vs_of(blk)
    for i in range(blk[BLOCK.n]):
        if vs[i, VS.active] == 0.0:
            park(blk, i)
            continue
        if vs[i, VS.sampled_k] != k and not measure(blk, i, k):
            continue
        if command(blk, i, k, t_stage):
            blk[BLOCK.remass] = 1
