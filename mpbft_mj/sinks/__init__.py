"""sinks/: where results go once a flight is scored, fed the trace (with the vehicle's shapes,
which physics put there) and the result: the text report, ``trace.csv`` and ``metrics.json``
(:mod:`.report`), the figures (:mod:`.plots`, :mod:`.linear_plots`), the paper's Table 3 view
(:mod:`.paper`), the Rerun recording (:mod:`.rerun_sink`; encoded by a process forked beside the
flight, :mod:`.recording_beside`) and its replay (:mod:`.rerun_replay`),
and FlightGear (:mod:`.flightgear`: the live UDP stream; :mod:`.fg_model`: the aircraft files;
:mod:`.fg_harness`: a real FlightGear for the tests).

A sink may import the configuration, the trace, the results (:mod:`mpbft_mj.evaluation`), the
linear reference and :mod:`mpbft_mj.files`; it never imports the engine's loop or a campaign,
and nothing upstream (config, physics, gnc, engine) imports a sink.
"""
