# @package params.ch5
# Chapter-5 controller options, read by conf/controller/*.yaml and the tracking pipelines.
# The default: the QP's beta term anchored at the equilibrium activation, beta and gamma relative to
# one muscle's |R e_i|^2 (unit-free), the smoothing weights selected once (smoothed, §5.3.1) and kept
# for the later controllers, selected values on a grid edge extend the grid.
#   ch5=thesis   -> the thesis-literal configuration (the tables as before the hold task, the anchored regulariser and the kd cap)
#   ch5=half_lap -> this one with the trial of before (the half-lap of the evaluation circle, no lookup lead)
regulariser: equilibrium   # beta*||u - u_eq(q_r)||^2 (equilibrium) or beta*||u||^2 (norm, eq. 5.7)
qp_units: relative         # relative (R / rms column norm) | si (m/s) | cm (the thesis's cm/s)
model: one_step            # one_step (thesis eq. 5.1) | carry_over (qd' = A qd + R u; QP and Algorithm 3)
kd_eff_max: auto           # applied kd*dt/2 capped at min(1, 1/mean tr(A)/d) of the identified carry-over (null: no cap)
carry_over: true           # identify A beside R (the avm table's A; the step_response figure)
reselect_weights: true     # select_schedule re-selects (alpha, beta, gamma) per scheduled controller from
                           # schedule_weights; false: the smoothed controller's choice is kept (the thesis's way)
extend_edges: 2            # a selected kp / kd / gains_scale / kd_scale on its grid edge extends that axis (up to 2 values)
# (alpha, beta, gamma) candidates of the smoothing selection, in the units above: beta / alpha = how
# strongly the null space is held at u_eq relative to one muscle's tracking term (0.05 ... 4)
weights: [[1.0, 0.0, 0.0], [0.95, 0.05, 0.0], [0.8, 0.2, 0.0], [0.5, 0.5, 0.0], [0.2, 0.8, 0.0],
          [0.78, 0.2, 0.02]]
# the selections' trial task (stages/tracking.py trial_task / trial_trajectory; the experiments'
# params.select.trial_laps): a number = that many laps of the evaluation circle from its start, or a
# neighbouring circle {laps, radius_scale, centre_shift: [da, db] (fractions of the radius),
# direction: +1 | -1, phase (rad, added)}, or a list of those (run one after the other); never the
# evaluation circle itself (trial_task refuses it). The default: one lap each of the circles of 0.9
# and 1.1 x the evaluation radius about its centre — every posture of the lap, from both sides,
# without the evaluation circle. Why: the half-lap of before (the evaluation circle's first half,
# ch5=half_lap) never saw the 2-D posture change in the lap's last tenth, so the lookup lead below,
# selected there, made the evaluation worse (README, issue 23).
trial: [{laps: 1.0, radius_scale: 0.9}, {laps: 1.0, radius_scale: 1.1}]
# the selections' trial also holds three still targets (other equilibria than the evaluation's hold
# points: seed 1 vs the tables' seed 0); score = trial circle error + trial hold error. null: the circle only.
trial_hold: {_target_: motorlab.tasks.HoldTask, n_points: 3, seed: 1, settle: 0.2, duration: 0.2, dt: "${params.dt}"}
# neighbours of the equilibrium lookup u_eq(q_r) (the passive term and the anchor), selected by
# select_schedule for each scheduled controller on its trial after the gains grid (a coordinate step). Why: the
# thesis's 1-NN u_eq jumps between the redundant equilibria of neighbouring postures as the reference
# moves (2-D, 39,000 tablet pairs: |du_eq| 0.15 per step along the circle = the passive controller's
# chatter of 0.165 there, 0.05 with the 2,000 quick-scale pairs); an IDW mean of k of them varies
# smoothly (k = 30: 0.02 per step). At a still target the lookup does not move (the hold chatter is low).
ueq_k: [1, 3, 10, 30, 100]
# the lead of that lookup (s): a coordinate step after ueq_k selects u_eq at q_r + lead * qd_r on the
# trial (0 = at q_r, the thesis, which ignores the target velocity in v_p). Why: the passive term and
# the anchor hold the finger at the equilibrium of q_r, which it reaches only after its activation
# and mechanical lag; where the lap asks for a change of the unobserved posture (2-D: DIP from its
# -15 deg range end) the lag peaks. Selected on the half-lap trial it made the 2-D evaluation worse
# (0.0107 / 0.0757 -> 0.0131 / 0.0839 cm: the trial never saw the last tenth of the lap); on the
# full-lap neighbouring circles above the tables are (thesis scale, passive) 2-D 0.0088 / 0.0678
# (half-lap, no lead: 0.0107 / 0.0757), 3-D 0.0186 / 0.1005 (0.0224 / 0.1047; README). null: no
# lead (ch5=half_lap, ch5=thesis).
ueq_lead: [0.0, 0.01, 0.02, 0.04, 0.06, 0.08, 0.12, 0.16]
# then a floor on the applied kd*dt/2 (0 = none), selected the same way (a coordinate step after ueq_k).
# Why: Algorithm 3's NNLS leaves kd = 0 at about a third of the 2-D gains table (the kd >= 0 corner) and
# kd_scale keeps 0 at 0, so where the lookup averages such entries the velocity loop has no damping.
kd_eff_min: [0.0, 0.125, 0.25, 0.5]
# last, the cap on the applied kd*dt/2, selected the same way (a coordinate step after kd_eff_min;
# the floor is never above it). Why: the auto cap (kd_eff_max above, from the carry-over) ignores the
# muscles' activation lag; on the 2-D finger at thesis scale the passive controller's kd*dt/2 switched
# between the floor 0.5 and the auto cap 0.75 as the gains lookup followed its own velocity, and one
# hold point locked into a 5-step limit cycle (hold chatter 0.099 per step). Only the auto cap itself
# and the values below it are tried (the carry-over bound; the lag it leaves out only lowers it).
kd_eff_max_candidates: [1.0, 0.75, 0.5, 0.35, 0.25]
# the weights select_schedule crosses with the gains' level and damping (reselect_weights: true)
schedule_weights: [[0.95, 0.05, 0.0], [0.8, 0.2, 0.0], [0.5, 0.5, 0.0]]
