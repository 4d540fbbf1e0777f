"""campaigns/: many flights of one scenario, and what they say together: robustness sets and
their severity sweeps (:mod:`.robustness`, :mod:`.stress`), Monte Carlo campaigns on local workers
or Dask (:mod:`.montecarlo`, its tables and resumable folders; :mod:`.workers`, the processes and
threads that fly its batches) and gain tuning (:mod:`.tune`).

Each campaign builds its scenarios from :mod:`mpbft_mj.config`, flies them through
:mod:`mpbft_mj.engine`, scores every flight with :mod:`mpbft_mj.evaluation` and writes through
:mod:`mpbft_mj.sinks` and :mod:`mpbft_mj.files`. It may import any of those (and the linear
reference); nothing but ``cli`` and ``bench`` imports a campaign.
"""
