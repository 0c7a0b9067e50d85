"""Workflows: what a user runs on top of the kernel, each with a Python API.

Side by side, each unaware of the others except through the layers below:

* :mod:`.sweep` — the sweep engine: grids of scenarios as compiled, vmapped,
  sharded chunks, stored as labelled datasets; studies register model builders,
  metric kinds and analyses with it;
* :mod:`.fitting` — least-squares fits of any model parameters to any data
  (optimistix), and the servovalve bench fit (:mod:`.fitting.servovalve_bench`);
* :mod:`.effect_search` — the one engine that finds the effect a calibrated model
  lacks (score tests, refits, BIC, held-out confirmation);
* :mod:`.diagnosis` — that search on rig time series and servovalve bench curves,
  with the effect library and an independent record generator;
* :mod:`.linearisation` — operating points, (A, B, C, D) by autodiff, poles and
  frequency responses of any system (a circuit too);
* :mod:`.actuator` — the grey-box fit of a sampled actuator record;
* :mod:`.valve_accuracy` — how accurate the simplified valve model is (thesis
  Chapter 3);
* :mod:`.bulk_modulus_robustness` — how robust the tracking controller is to the
  bulk modulus (thesis Chapter 5).
"""
