# UN R157's careful and competent human driver: perceive a cut-in, cut-out or lead braking, react, then brake at 0.774 g.
# UN R157 Annex 3's "careful and competent human driver" (pipeline/planning/cc_driver.py): perceives
# a lateral move of 0.375 m towards its lane (cut-in), out of it with a vehicle beyond (cut-out), or
# a lead decelerating harder than 5 m/s^2; 0.4 s risk perception + 0.75 s reaction, then brakes to
# 0.774 g at 12.65 m/s^3; and AEB below a 1.5 s TTC. Values as commonly quoted (and as esmini's R157
# reference driver uses them); see the module docstrings.
name: cc_driver
_target_: pipeline.planning.cc_driver.R157CCDriverAgent
lateral_threshold_m: 0.375
perception_s: 0.4
reaction_s: 0.75
max_decel_g: 0.774
jerk_mps3: 12.65
lane_width_m: ${scenario.lane_width_m}
lead_decel_threshold_mps2: 5.0
aeb_ttc_s: 1.5             # the model vehicle's AEB (esmini's reference driver): below this TTC to a car covering its front...
aeb_decel_g: 0.85          # ...it brakes to 0.85 g...
aeb_jerk_mps3: 13.9        # ...reached in 0.6 s...
aeb_overlap_tolerance_m: 0.1   # ...a car "covers" its front when their lateral offset is within this
