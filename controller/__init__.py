"""Controller and simulator of rolling-contacts (Paljug, Yun, Kumar 1992, Sections 2, 3, 5).

Two planar 3-R arms (Table 1) with flat palms hold a ball by rolling contacts.
``arms`` (parameters, kinematics, Eq. (5) terms), ``contact`` (rolling
constraints), ``plant`` (full-coordinate closed-chain simulation with contact
events), ``task_space`` (the controller's model, Eqs. (7)-(14)), ``control``
(Section 3.2 feedback), ``simulate`` (Section 5 scenarios), ``plan_source``
(plans in process or over HTTP), ``cli`` (the ``simulate`` subcommand).
"""
