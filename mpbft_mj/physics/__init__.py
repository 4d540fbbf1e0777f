"""physics/: the plant. What MuJoCo steps and every force beside its own, compiled into its
callbacks: the vehicle models (:mod:`.model` planar, :mod:`.model6` 6-DOF: MJCF built from the
validated scenario), MuJoCo's two callbacks (:mod:`.callbacks`: one compiled shell for both
kinds), the two vehicle kinds' compiled laws inside them (:mod:`.planar`, :mod:`.six`), what they
share (:mod:`.sampling`: a control sample's common steps; :mod:`.plant`: the block of addresses,
stops, the trace rows; :mod:`.mass`:
mass depletion; :mod:`.contact`: contact detection and the watch for the first contact;
:mod:`.touchdown`: the first contact's record), the forces (:mod:`.forces`; :mod:`.air`: wind,
Dryden turbulence, aerodynamics, the US 1976 density; :mod:`.atmosphere`: the library it comes
from), the batch of vehicles the loop flies (:mod:`.batch`, :mod:`.vehicles`), MuJoCo's ABI
(:mod:`.abi`), and Python handles of the compiled force laws (:mod:`.wind`).

physics may import :mod:`mpbft_mj.config`, :mod:`mpbft_mj.compiled`, :mod:`mpbft_mj.trace` and
:mod:`mpbft_mj.gnc` (the flight computer runs inside its control callback); never the engine's
loop, the evaluation, a campaign or a sink.
"""
