"""One-off studies behind the documentation's choices, each with its own entry point (``python -m studies.NAME``).

They use the library (``bench``, ``plant``, ``governors``) and are not part of it:

* :mod:`studies.contact_study`: the contact-model study behind docs/plant.md section 2b;
* :mod:`studies.mujoco_study`: the measurements behind the MuJoCo plant's options (docs/mujoco.md);
* :mod:`studies.two_plants`: every enforcer's headline metrics on the HROM and on MuJoCo (reports/two_plants.md);
* :mod:`studies.stress_overview`: the stress suite's overview page (reports/stress/overview.md).
"""
