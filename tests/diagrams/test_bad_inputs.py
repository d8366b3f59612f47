"""The bad-input corpus: every bad scenario file, value or flag exits with status 2 and one
line naming the key (or flag), the value and the limit; no traceback, nothing simulated,
nothing written.

Each row is an oracle: the exact key and limit must appear in the message."""

import re

import pytest

from diagrams.run import main

SLOTTED = "mechanism: slotted_five_bar\n"
LEG = "{start: [0.0, 0.15], end: [0.0, 0.02], duration: 0.7, crossing: %s}"
CROSS = "{point: [-0.048, 0.067], time: 0.35, half_window: 0.1, velocity: [0.0, -0.374], %s}"


def leg(crossing_extra: str = "acceleration_magnitude: 2.0", **leg_keys) -> str:
    text = LEG % (CROSS % crossing_extra)
    for key, value in leg_keys.items():
        text = text.replace(f"{key}: ", f"{key}: {value}, _{key}: ", 1) if False else \
            re.sub(rf"{key}: [^,{{}}]+(\]|)", f"{key}: {value}", text, count=1)
    return f"trajectory: {{legs: [{text}]}}"


# --------------------------------------------------------------------------- file content
SYNTAX = [
    ("controller: {kind: robust", r"invalid YAML: line"),
    ("controller:\n\tkind: robust\n", r"invalid YAML: line 2"),
    ("name: a\n---\nname: b\n", r"2 YAML documents; a configuration file holds exactly one"),
    ("name: !!python/object/apply:os.system ['true']\n", r"tags \(such as !!python/\.\.\.\) are "
                                                          r"not allowed"),
    ("controller: {kind: robust, kind: pd}\n", r"line 1: duplicate key 'kind'"),
    ("name: a\nname: b\n", r"line 2: duplicate key 'name'"),
    ("- controller\n- robot\n", r"the file must be a mapping of keys .* got a list"),
    ("3.5\n", r"the file must be a mapping of keys .* got a number"),
    ("just text\n", r"the file must be a mapping of keys .* got a string"),
    ("", r"is empty: a scenario file states at least its name"),
    ("   \n\n", r"is empty"),
    ("controller: null\n", r"controller = null must be a mapping of keys, got a null"),
    ("robot: 3\n", r"robot = 3 must be a mapping of keys, got a number"),
    ("simulation: [1, 2]\n", r"simulation = \[1, 2\] must be a mapping of keys, got a list"),
    ("1: a\n", r"key 1 must be a string"),
    ("name: [unclosed\n", r"invalid YAML"),
    ("controller: {kind: 'robust}\n", r"invalid YAML"),
    ("name: a\n  bad_indent: 1\n", r"invalid YAML: line 2"),
]

TYPES = [
    ("name: 3\n", r"name = 3 must be a string, got a number"),
    ("mechanism: 3\n", r"mechanism = 3 is not one of \('five_bar', 'slotted_five_bar'\)"),
    ("mechanism: delta\n", r"mechanism = 'delta' is not one of"),
    ("controller: {natural_frequency: fast}\n",
     r"controller\.natural_frequency = 'fast' must be a number, got a string"),
    ("controller: {natural_frequency: true}\n",
     r"controller\.natural_frequency = True must be a number, got a boolean"),
    ("controller: {natural_frequency: [30]}\n",
     r"controller\.natural_frequency = \[30\] must be a number, got a list"),
    ("controller: {damping_ratio: null}\n", r"controller\.damping_ratio = null must be a number"),
    ("controller: {kind: 3}\n", r"controller\.kind = 3 must be a string"),
    ("controller: {epsilon: '0.1'}\n", r"controller\.epsilon = '0\.1' must be a number"),
    ("controller: {period: {a: 1}}\n", r"controller\.period = \{'a': 1\} must be a number"),
    ("controller: {model_scale: 1.1}\n", r"controller\.model_scale = 1\.1 must be a mapping"),
    ("controller: {model_scale: {inertia: 1.1}}\n",
     r"controller\.model_scale\.inertia = 1\.1 must be a list of numbers, got a number"),
    ("controller: {model_scale: {inertia: [a, b]}}\n",
     r"controller\.model_scale\.inertia\[0\] = 'a' must be a number"),
    ("controller: {model_scale: {mass: [0.9]}}\n",
     r"controller\.model_scale\.mass = \[0\.9\] must be a number"),
    ("controller: {torque_limit: big}\n", r"controller\.torque_limit = 'big' must be a number"),
    ("controller: {gain: 3}\n", r"unknown key controller\.gain \(known keys of controller"),
    ("controller: {kindd: robust}\n", r"unknown key controller\.kindd"),
    ("controllers: {}\n", r"unknown key controllers \(known keys: controller"),
    ("robot: {proximal_inertias: 1.1}\n",
     r"robot\.proximal_inertias = 1\.1 must be a list of numbers, got a number"),
    ("robot: {base_joints: [0.0, 0.1]}\n",
     r"robot\.base_joints\[0\] = 0\.0 must be a list of numbers, got a number"),
    ("robot: {working_mode: [1.5, -1]}\n",
     r"robot\.working_mode\[0\] = 1\.5 must be an integer, got a number"),
    ("robot: {end_effector_mass: heavy}\n", r"robot\.end_effector_mass = 'heavy' must be a "
                                            r"number"),
    ("robot: {wheels: 4}\n", r"unknown key robot\.wheels"),
    ("sensors: {delay_samples: 1.5}\n", r"sensors\.delay_samples = 1\.5 must be an integer"),
    ("sensors: {delay_samples: one}\n", r"sensors\.delay_samples = 'one' must be an integer"),
    ("sensors: {encoder_counts_per_revolution: 4096.5}\n",
     r"sensors\.encoder_counts_per_revolution = 4096\.5 must be an integer"),
    ("sensors: {noise: 1}\n", r"unknown key sensors\.noise"),
    ("estimator: {kernel_velocity: 3}\n", r"estimator\.kernel_velocity = 3 must be a string"),
    ("estimator: {ambiguity_distance: far}\n", r"estimator\.ambiguity_distance = 'far'"),
    ("simulation: {duration: long}\n", r"simulation\.duration = 'long' must be a number"),
    ("simulation: {max_steps: 1.5}\n", r"simulation\.max_steps = 1\.5 must be an integer"),
    ("simulation: {plant: [analytic]}\n", r"simulation\.plant = \['analytic'\] must be a "
                                          r"string"),
    ("simulation: {step: 0.001}\n", r"unknown key simulation\.step"),
    ("trajectory: {legs: 3}\n", r"trajectory\.legs = 3 must be a list of mappings"),
    ("trajectory: {legs: null}\n", r"trajectory\.legs = null must be a list of mappings"),
    ("trajectory: {legs: [3]}\n", r"trajectory\.legs\[0\] = 3 must be a mapping of keys"),
    ("trajectory: {legs: [{start: 0.15}]}\n",
     r"trajectory\.legs\[0\]\.start = 0\.15 must be a list of numbers, got a number"),
    ("trajectory: {legs: [{speed: 1}]}\n", r"unknown key trajectory\.legs\[0\]\.speed"),
    (leg("acceleration: 1.5") + "\n",
     r"trajectory\.legs\[0\]\.crossing\.acceleration = 1\.5 must be a list of numbers"),
    (leg("acceleration_magnitude: [1.5]") + "\n",
     r"trajectory\.legs\[0\]\.crossing\.acceleration_magnitude = \[1\.5\] must be a number"),
    ("trajectory: {legs: [{crossing: {velocity: -0.374}}]}\n",
     r"trajectory\.legs\[0\]\.crossing\.velocity = -0\.374 must be a list of numbers"),
    ("trajectory: {legs: [{crossing: 3}]}\n",
     r"trajectory\.legs\[0\]\.crossing = 3 must be a mapping of keys"),
    ("trajectory: {criterion_tolerance_deg: small}\n",
     r"trajectory\.criterion_tolerance_deg = 'small' must be a number"),
]

VALUES = [
    # controller
    ("controller: {kind: adaptive}\n", r"controller\.kind = 'adaptive' is not one of "
                                       r"\('robust', 'robust_tracking', 'classical', 'pd', "
                                       r"'tvlqr'\)"),
    ("controller: {natural_frequency: 0.0}\n", r"controller\.natural_frequency = 0\.0 must be "
                                               r"positive and finite \[rad/s\]"),
    ("controller: {natural_frequency: -30.0}\n", r"controller\.natural_frequency = -30\.0"),
    ("controller: {natural_frequency: .nan}\n", r"controller\.natural_frequency = nan must be "
                                                r"positive and finite"),
    ("controller: {natural_frequency: .inf}\n", r"controller\.natural_frequency = inf must be "
                                                r"positive and finite"),
    ("controller: {natural_frequency: 1.0e6}\n", r"controller\.natural_frequency = 1000000\.0 "
                                                 r"must be ≤ 10000 rad/s"),
    ("controller: {damping_ratio: 0.0}\n", r"controller\.damping_ratio = 0\.0 must be positive"),
    ("controller: {damping_ratio: .nan}\n", r"controller\.damping_ratio = nan must be positive"),
    ("controller: {epsilon: 0.5}\n", r"controller\.epsilon = 0\.5 is outside the open interval"),
    ("controller: {epsilon: 0.0}\n", r"controller\.epsilon = 0\.0 is outside"),
    ("controller: {epsilon: -0.1}\n", r"controller\.epsilon = -0\.1 is outside"),
    ("controller: {epsilon: .nan}\n", r"controller\.epsilon = nan"),
    ("controller: {epsilon_s: 0.7}\n", r"controller\.epsilon_s = 0\.7 is outside"),
    ("controller: {epsilon_s: .inf}\n", r"controller\.epsilon_s = inf"),
    ("controller: {period: -0.001}\n", r"controller\.period = -0\.001 must be ≥ 0 s"),
    ("controller: {period: .nan}\n", r"controller\.period = nan must be ≥ 0 s"),
    ("controller: {period: 1.0e-9}\n", r"controller\.period = 1e-09 s is below the smallest "
                                       r"supported period 1e-05 s"),
    ("controller: {kind: tvlqr, tvlqr: {solver: magic}}\n",
     r"controller\.tvlqr\.solver = 'magic' is not one of \('riccati', 'drake'\)"),
    ("controller: {tvlqr: {hold_horizon: 0.0}}\n",
     r"controller\.tvlqr\.hold_horizon = 0\.0 must be positive"),
    ("controller: {tvlqr: {state_weights: [1.0]}}\n", r"controller\.tvlqr: "),
    ("controller: {tvlqr: {gain: 1}}\n", r"unknown key controller\.tvlqr\.gain"),
    ("controller: {torque_limit: 0.0}\n", r"controller\.torque_limit = 0\.0 must be positive"),
    ("controller: {torque_limit: -2.0}\n", r"controller\.torque_limit = -2\.0 must be positive"),
    ("controller: {torque_limit: .nan}\n", r"controller\.torque_limit = nan must be positive"),
    ("controller: {friction_smoothing_velocity: -1.0}\n",
     r"controller\.friction_smoothing_velocity = -1\.0 must be ≥ 0 rad/s"),
    ("controller: {model_scale: {mass: 0.0}}\n", r"controller\.model_scale\.mass = 0\.0 must be "
                                                 r"positive"),
    ("controller: {model_scale: {mass: .nan}}\n", r"controller\.model_scale\.mass = nan"),
    ("controller: {model_scale: {friction: -1.0}}\n",
     r"controller\.model_scale\.friction = -1\.0 must be positive"),
    ("controller: {model_scale: {inertia: [1.0, -1.0]}}\n",
     r"controller\.model_scale\.inertia\[1\] = -1\.0 must be positive"),
    ("controller: {model_scale: {inertia: [1.0]}}\n",
     r"controller\.model_scale\.inertia = \[1\.0\] must be a list of 2 finite numbers"),
    ("controller: {model_scale: {inertia: [1.0, 1.0, 1.0]}}\n",
     r"controller\.model_scale\.inertia = \[1\.0, 1\.0, 1\.0\] must be a list of 2"),
    ("controller: {uncertainty: {geometry: -1.0e-4}}\n",
     r"controller\.uncertainty\.geometry = -0\.0001 must be in \[0\.0, 0\.005\] m"),
    ("controller: {uncertainty: {geometry: 0.01}}\n",
     r"controller\.uncertainty\.geometry = 0\.01 must be in \[0\.0, 0\.005\] m"),
    ("controller: {uncertainty: {encoder_offset: .nan}}\n",
     r"controller\.uncertainty\.encoder_offset = nan must be in \[0\.0, 0\.1\] rad"),
    ("controller: {uncertainty: {encoder_offset: wide}}\n",
     r"controller\.uncertainty\.encoder_offset = 'wide' must be"),
    # supervisor
    ("supervisor: {reaction: hold}\n", r"supervisor\.reaction = 'hold' needs "
                                       r"supervisor\.validation = true"),
    ("supervisor: {validation: true, reaction: stop}\n",
     r"supervisor\.reaction = 'stop' is not one of \('none', 'hold', 'replan'\)"),
    ("supervisor: {validation: true, reaction: replan, retry_time_scale: 0.5}\n",
     r"supervisor\.retry_time_scale = 0\.5 must be in \[1\.0, 10\.0\]"),
    ("supervisor: {validation: true, reaction: replan, retry_time_scale: .nan}\n",
     r"supervisor\.retry_time_scale = nan must be in \[1\.0, 10\.0\]"),
    ("supervisor: {validation: true, reaction: replan, max_retries: 1.5}\n",
     r"supervisor\.max_retries = 1\.5 must be"),
    ("supervisor: {validation: true, reaction: replan, max_retries: 9}\n",
     r"supervisor\.max_retries = 9 must be an integer in \[0, 5\]"),
    ("supervisor: {validation: true, reaction: replan, retry_epsilon: 0.5}\n",
     r"supervisor\.retry_epsilon = 0\.5 is outside the open interval \(0, 0\.5\)"),
    ("supervisor: {validation: true, reaction: replan, retry_epsilon_s: .nan}\n",
     r"supervisor\.retry_epsilon_s = nan is outside the open interval \(0, 0\.5\)"),
    ("supervisor: {validation: true, reaction: replan, retry_epsilon: wide}\n",
     r"supervisor\.retry_epsilon = 'wide' must be"),
    ("supervisor: {validation: true, reaction: hold, retry_epsilon: 0.1}\n",
     r"supervisor\.retry_epsilon = 0\.1 applies to supervisor\.reaction = 'replan' only "
     r"\(got 'hold'\)"),
    ("controller: {kind: classical}\n"
     "supervisor: {validation: true, reaction: replan, retry_epsilon_s: 0.1}\n",
     r"supervisor\.retry_epsilon_s = 0\.1 needs a controller of the kinds "
     r"\('robust', 'robust_tracking'\), got controller\.kind = 'classical'"),
    ("supervisor: {validation: true, reaction: replan, retry_natural_frequency: 0.0}\n",
     r"supervisor\.retry_natural_frequency = 0\.0 must be in \[0\.001, 10000\.0\] rad/s"),
    ("supervisor: {validation: true, reaction: replan, retry_natural_frequency: fast}\n",
     r"supervisor\.retry_natural_frequency = 'fast' must be"),
    ("supervisor: {validation: true, reaction: none, retry_natural_frequency: 30.0}\n",
     r"supervisor\.retry_natural_frequency = 30\.0 applies to supervisor\.reaction = "
     r"'replan' only \(got 'none'\)"),
    ("supervisor: {validation: 1}\n", r"supervisor\.validation = 1 must be true or false"),
    ("supervisor: {validation: true, acceleration_margin: -1.0}\n",
     r"supervisor\.acceleration_margin = -1\.0 must be in \[0\.0, 100\.0\]"),
    ("supervisor: {validation: true, kinematic_cue: sideways}\n",
     r"supervisor\.kinematic_cue = 'sideways' is not one of \('auto', 'reckoned', "
     r"'ballistic'\)"),
    ("supervisor: {validation: true, kinematic_cue: 1}\n",
     r"supervisor\.kinematic_cue = 1 must be a string, got a number"),
    ("controller: {period: 0.0}\nsupervisor: {validation: true}\n",
     r"supervisor\.validation = true needs a sampled controller"),
    # sensors
    ("sensors: {delay_samples: -1}\n", r"sensors\.delay_samples = -1 must be an integer in "
                                       r"\[0, 1000\]"),
    ("sensors: {delay_samples: 100000000}\n", r"sensors\.delay_samples = 100000000 must be an "
                                              r"integer in \[0, 1000\]"),
    ("sensors: {encoder_counts_per_revolution: -4}\n",
     r"sensors\.encoder_counts_per_revolution = -4 must be an integer in \[0, "),
    ("controller: {period: 0.0}\nsensors: {delay_samples: 2}\n",
     r"sensors: quantization and delay need a sampled controller \(controller\.period > 0\)"),
    ("controller: {period: 0.0}\nsensors: {encoder_counts_per_revolution: 4096}\n",
     r"quantization and delay need a sampled controller"),
    # estimator
    ("estimator: {kernel_velocity: magic}\n", r"estimator\.kernel_velocity = 'magic' is not one "
                                              r"of \('held', 'desired'\)"),
    ("estimator: {ambiguity_distance: -0.001}\n", r"estimator\.ambiguity_distance = -0\.001 "
                                                  r"must be ≥ 0 m"),
    ("estimator: {ambiguity_distance: .nan}\n", r"estimator\.ambiguity_distance = nan"),
    ("estimator: {max_anchor_age: 0.0}\n", r"estimator\.max_anchor_age = 0\.0 must be positive"),
    ("estimator: {max_anchor_age: .inf}\n", r"estimator\.max_anchor_age = inf must be positive "
                                            r"and finite"),
    # simulation
    ("simulation: {duration: 0.0}\n", r"simulation\.duration = 0\.0 must be positive and "
                                      r"finite \[s\]"),
    ("simulation: {duration: -1.0}\n", r"simulation\.duration = -1\.0 must be positive"),
    ("simulation: {duration: .inf}\n", r"simulation\.duration = inf must be positive and finite"),
    ("simulation: {duration: 1000000}\n", r"simulation\.duration = 1e\+06 s at a step of "
                                          r"0\.001 s is 1e\+09 integrator steps .* over the "
                                          r"budget simulation\.max_steps = 2000000"),
    ("simulation: {duration: 3000.0}\n", r"over the budget simulation\.max_steps = 2000000"),
    ("simulation: {max_steps: 0}\n", r"simulation\.max_steps = 0 must be an integer in "
                                     r"\[1, 1000000000000\]"),
    ("simulation: {max_step: -1.0}\n", r"simulation\.max_step = -1\.0 must be positive"),
    ("simulation: {max_step: 1.0e-12}\n", r"simulation\.max_step = 1e-12 s is below the "
                                          r"smallest supported step 1e-06 s"),
    ("simulation: {accuracy: 0.0}\n", r"simulation\.accuracy = 0\.0 must be in \[1e-12, 1\.0\]"),
    ("simulation: {accuracy: 2.0}\n", r"simulation\.accuracy = 2\.0 must be in \[1e-12, 1\.0\]"),
    ("simulation: {accuracy: .nan}\n", r"simulation\.accuracy = nan must be in"),
    ("simulation: {integrator: euler}\n", r"simulation\.integrator = 'euler' is not one of "
                                          r"\('runge_kutta3'"),
    ("simulation: {plant: mujoco}\n", r"simulation\.plant = 'mujoco' is not one of "
                                      r"\('analytic', 'multibody'\)"),
    ("simulation: {max_joint_error_rad: 0.0}\n", r"simulation\.max_joint_error_rad = 0\.0 must "
                                                 r"be positive"),
    ("simulation: {max_torque_Nm: .nan}\n", r"simulation\.max_torque_Nm = nan must be positive"),
    ("simulation: {type1_margin: -0.1}\n", r"simulation\.type1_margin = -0\.1 must be in "
                                           r"\[0\.0, 0\.5\]"),
    ("simulation: {type1_margin: .nan}\n", r"simulation\.type1_margin = nan must be in"),
    ("simulation: {plant: multibody, type1_margin: 0.02}\n",
     r"simulation\.type1_margin = 0\.02 does not apply to simulation\.plant = 'multibody'"),
    ("simulation: {multibody_time_step: 0.001}\n",
     r"simulation\.multibody_time_step = 0\.001 applies to simulation\.plant = 'multibody' "
     r"only"),
    ("simulation: {plant: multibody, multibody_time_step: 0.1}\n",
     r"simulation\.multibody_time_step = 0\.1 must be in \[1e-05, 0\.01\] s"),
    # robot
    ("robot: {proximal_lengths: [0.09, 0.0]}\n", r"robot: proximal_lengths must be positive"),
    ("robot: {proximal_lengths: [0.09]}\n", r"robot\.proximal_lengths = \[0\.09\] must be a list "
                                            r"of 2 finite numbers"),
    ("robot: {proximal_lengths: [0.09, .nan]}\n", r"robot\.proximal_lengths = \[0\.09, nan\] "
                                                  r"must be a list of 2 finite numbers"),
    ("robot: {distal_lengths: [0.09, -0.09]}\n", r"robot: distal_lengths must be positive"),
    ("robot: {distal_lengths: []}\n", r"robot\.distal_lengths = \[\] must be a list of 2"),
    ("robot: {working_mode: [1]}\n", r"robot\.working_mode = \[1\] must be two signs, each "
                                     r"\+1 or -1"),
    ("robot: {working_mode: [5, 0]}\n", r"robot\.working_mode = \[5, 0\] must be two signs"),
    ("robot: {base_joints: [[0.0, 0.0]]}\n", r"robot\.base_joints = \[\[0\.0, 0\.0\]\] must be "
                                             r"two points"),
    ("robot: {base_joints: [[0.0], [0.1, 0.0]]}\n", r"robot\.base_joints\[0\] = \[0\.0\] must be "
                                                    r"a list of 2 finite numbers"),
    ("robot: {base_joints: [[.inf, 0.0], [0.1, 0.0]]}\n",
     r"robot\.base_joints\[0\] = \[inf, 0\.0\] must be a list of 2 finite numbers"),
    ("robot: {proximal_inertias: [0.0133, -1.0]}\n", r"robot: proximal_inertias"),
    ("robot: {proximal_inertias: [0.0133, .nan]}\n", r"robot\.proximal_inertias = "
                                                     r"\[0\.0133, nan\] must be a list of 2 "
                                                     r"finite numbers"),
    ("robot: {end_effector_mass: 0.0}\n", r"robot\.end_effector_mass = 0\.0 must be positive"),
    ("robot: {end_effector_mass: -0.5}\n", r"robot\.end_effector_mass = -0\.5 must be positive"),
    ("robot: {end_effector_mass: .nan}\n", r"robot\.end_effector_mass = nan must be positive"),
    ("robot: {coulomb_friction: [0.3]}\n", r"robot\.coulomb_friction = \[0\.3\] must be a list "
                                           r"of 2"),
    ("robot: {friction_offsets: [.nan, 0.0]}\n", r"robot\.friction_offsets = \[nan, 0\.0\] must "
                                                 r"be a list of 2 finite numbers"),
    ("robot: {friction_smoothing_velocity: -0.05}\n", r"robot\.friction_smoothing_velocity = "
                                                      r"-0\.05 must be ≥ 0 rad/s"),
    ("robot: {coulomb_friction: [-0.3, 0.4]}\n", r"robot: coulomb_friction"),
    # trajectory
    ("trajectory: {legs: []}\n", r"trajectory\.legs is empty: give at least one leg"),
    ("trajectory: {criterion_tolerance_deg: .nan}\n",
     r"trajectory\.criterion_tolerance_deg = nan must be in \[1e-06, 10\.0\] deg"),
    ("trajectory: {criterion_tolerance_deg: 45.0}\n",
     r"trajectory\.criterion_tolerance_deg = 45\.0 must be in \[1e-06, 10\.0\] deg"),
    ("trajectory: {criterion_tolerance_deg: 0.0}\n", r"trajectory\.criterion_tolerance_deg = "
                                                     r"0\.0 must be in"),
    ("trajectory: {locus_tolerance: .inf}\n", r"trajectory\.locus_tolerance = inf must be in "
                                              r"\[1e-09, 0\.005\] m"),
    ("trajectory: {locus_tolerance: 0.1}\n", r"trajectory\.locus_tolerance = 0\.1 must be in"),
    ("trajectory: {locus_tolerance: -0.001}\n", r"trajectory\.locus_tolerance = -0\.001"),
    ("trajectory: {type1_margin: -0.05}\n", r"trajectory\.type1_margin = -0\.05 must be in "
                                            r"\[0\.0, 0\.49\]"),
    ("trajectory: {type1_margin: .nan}\n", r"trajectory\.type1_margin = nan must be in"),
    ("trajectory: {type1_margin: 0.9}\n", r"trajectory\.type1_margin = 0\.9 must be in"),
    (leg(duration="0.0") + "\n", r"trajectory\.legs\[0\]\.duration = 0\.0 must be in "
                                 r"\[0\.001, 600\.0\] s"),
    (leg(duration="1000000") + "\n", r"trajectory\.legs\[0\]\.duration = 1000000\.0 must be in "
                                     r"\[0\.001, 600\.0\] s"),
    (leg(duration=".nan") + "\n", r"trajectory\.legs\[0\]\.duration = nan must be in"),
    ("trajectory: {legs: [{start: [0.0, 0.15], end: [0.0]}]}\n",
     r"trajectory\.legs\[0\]\.end = \[0\.0\] must be a list of 2 finite numbers \[m\]"),
    ("trajectory: {legs: [{start: [.nan, 0.15]}]}\n",
     r"trajectory\.legs\[0\]\.start = \[nan, 0\.15\] must be a list of 2 finite numbers"),
    (leg("acceleration_magnitude: .nan") + "\n",
     r"trajectory\.legs\[0\]\.crossing\.acceleration_magnitude = nan must be finite"),
    (leg("acceleration_magnitude: .inf") + "\n",
     r"trajectory\.legs\[0\]\.crossing\.acceleration_magnitude = inf must be finite"),
    (leg("acceleration: [2.0, .nan]") + "\n",
     r"trajectory\.legs\[0\]\.crossing\.acceleration = \[2\.0, nan\] must be a list of 2 finite"),
    (leg("acceleration: [2.0]") + "\n",
     r"trajectory\.legs\[0\]\.crossing\.acceleration = \[2\.0\] must be a list of 2"),
    (leg("acceleration_magnitude: 2.0, acceleration: [2.0, 0.469]") + "\n",
     r"trajectory\.legs\[0\]\.crossing: give exactly one of acceleration \(vector\) and "
     r"acceleration_magnitude"),
    ("trajectory: {legs: [{crossing: {point: [-0.048, 0.067], time: 0.35, half_window: 0.1, "
     "velocity: [0.0, -0.374]}}]}\n",
     r"trajectory\.legs\[0\]\.crossing: give exactly one of acceleration"),
    (leg("acceleration_magnitude: 2.0").replace("half_window: 0.1", "half_window: 0.0") + "\n",
     r"trajectory\.legs\[0\]\.crossing\.half_window = 0\.0 must be positive"),
    (leg("acceleration_magnitude: 2.0").replace("time: 0.35", "time: .nan") + "\n",
     r"trajectory\.legs\[0\]\.crossing\.time = nan must be finite"),
    (leg("acceleration_magnitude: 2.0").replace("point: [-0.048, 0.067]",
                                                "point: [-0.048, .nan]") + "\n",
     r"trajectory\.legs\[0\]\.crossing\.point = \[-0\.048, nan\] must be a list of 2 finite"),
    (leg("acceleration_magnitude: 2.0").replace("velocity: [0.0, -0.374]", "velocity: [.nan, 0]")
     + "\n", r"trajectory\.legs\[0\]\.crossing\.velocity = \[nan, 0\.0\] must be a list of 2 "
             r"finite"),
    # planning (the planner's own checks, after the values)
    (leg("acceleration: [2.0, 0.9]") + "\n", r"off the admissible direction"),
    (leg("acceleration_magnitude: 2.0").replace("point: [-0.048, 0.067]", "point: [-0.03, 0.067]")
     + "\n", r"trajectory: leg 1 crossing: point .* mm from the Type 2 locus .* limit "
              r"1\.000 mm"),
    ("trajectory: {legs: [{start: [0.0, 0.15], end: [0.5, 0.5], duration: 0.7}]}\n",
     r"out of reach"),
    ("trajectory: {legs: [{start: [0.0, 0.15], end: [0.0, 0.02], duration: 0.7, crossing: null}"
     "]}\n", r"trajectory: leg 1 crosses the Type 2 locus 1 times .* planned 0"),
]

SLOTTED_ROWS = [
    (SLOTTED + "sensors: {slot_counts_per_revolution: -1}\n",
     r"sensors\.slot_counts_per_revolution = -1 must be an integer in \[0, "),
    (SLOTTED + "sensors: {slot_counts_per_revolution: 1.5}\n",
     r"sensors\.slot_counts_per_revolution = 1\.5 must be an integer"),
    (SLOTTED + "controller: {kind: pd}\n", r"controller\.kind = 'pd' is not one of "
                                           r"\('robust', 'classical', 'robust_tracking'\)"),
    (SLOTTED + "controller: {kind: robust_tracking, projection: none}\n",
     r"controller\.projection = 'none' does not apply to robust_tracking"),
    (SLOTTED + "controller: {kind: robust_tracking, uncertainty: {mass: 0.99}}\n",
     r"controller\.uncertainty\.mass = 0\.99 must be in \[0\.0, 0\.95\]"),
    (SLOTTED + "controller: {uncertainty: {geometry: 0.001}}\n",
     r"unknown key controller\.uncertainty\.geometry \(known keys"),
    (SLOTTED + "controller: {kind: robust_tracking, tracking: {adaptation_gain: -1}}\n",
     r"controller\.tracking\.adaptation_gain = -1(\.0)? must be ≥ 0"),
    (SLOTTED + "controller: {kind: robust_tracking, tracking: {error_filter: 100.0}}\n",
     r"controller: error_filter λ = 100\.0 must be in \(0, Kd = 60\.0\)"),
    (SLOTTED + "controller: {projection: half}\n", r"controller\.projection = 'half' is not one "
                                                   r"of \('paper', 'slot_share', 'none'\)"),
    (SLOTTED + "controller: {kind: classical, projection: none}\n",
     r"controller\.projection = 'none' applies to the robust law only"),
    (SLOTTED + "controller: {epsilon_p: 0.7}\n", r"controller\.epsilon_p \[m\] = 0\.7 is outside"),
    (SLOTTED + "controller: {epsilon_s: .nan}\n", r"controller\.epsilon_s \[m\] = nan"),
    (SLOTTED + "controller: {epsilon: 0.1}\n", r"unknown key controller\.epsilon \(known keys"),
    (SLOTTED + "controller: {period: -1.0}\n", r"controller\.period = -1\.0 must be ≥ 0 s"),
    (SLOTTED + "controller: {model_scale: {slot_inertia: 0.0}}\n",
     r"controller\.model_scale\.slot_inertia = 0\.0 must be positive"),
    (SLOTTED + "controller: {model_scale: {slider_mass: .nan}}\n",
     r"controller\.model_scale\.slider_mass = nan must be positive"),
    (SLOTTED + "sensors: {theta_source: magic}\n", r"sensors\.theta_source = 'magic' is not one "
                                                   r"of \('slot_encoder', 'reference'\)"),
    (SLOTTED + "sensors: {theta_epsilon: 0.0}\n", r"sensors\.theta_epsilon \[m\] = 0\.0 is "
                                                  r"outside"),
    (SLOTTED + "trajectory: {type1_margin: .nan}\n", r"trajectory\.type1_margin = nan must be in "
                                                     r"\[0\.0, 0\.49\]"),
    (SLOTTED + "trajectory: {type2_margin: -1}\n", r"trajectory\.type2_margin = -1\.0 must be in "
                                                   r"\[0\.0, 0\.49\]"),
    (SLOTTED + "trajectory: {duration: 0.0}\n", r"trajectory\.duration = 0\.0 must be in "
                                                r"\[0\.001, 600\.0\] s"),
    (SLOTTED + "trajectory: {crossing_angular_acceleration: 5.0}\n",
     r"violates the LPJTS criterion"),
    (SLOTTED + "trajectory: {start_offset: -0.03}\n", r"opposite signs"),
    (SLOTTED + "trajectory: {start_angle: fast}\n", r"trajectory\.start_angle = 'fast' must be a "
                                                    r"number"),
    (SLOTTED + "robot: {pivot: [0.0, 0.5]}\n", r"out of reach"),
    (SLOTTED + "robot: {pivot: [0.0]}\n", r"robot\.pivot = \[0\.0\] must be a list of 2 finite "
                                          r"numbers \[m\]"),
    (SLOTTED + "robot: {slot_inertia: -1.0}\n", r"robot\.slot_inertia = -1\.0 must be positive"),
    (SLOTTED + "robot: {slider_mass: 0.0}\n", r"robot\.slider_mass = 0\.0 must be positive"),
    (SLOTTED + "robot: {five_bar: {end_effector_mass: -1.0}}\n",
     r"robot\.end_effector_mass = -1\.0 must be positive"),
    (SLOTTED + "simulation: {duration: 0.3}\n", r"simulation\.duration = 0\.3 s is shorter "
                                                r"than the arch"),
    (SLOTTED + "simulation: {plant: multibody}\n", r"unknown key simulation\.plant"),
    (SLOTTED + "simulation: {duration: 1.0e5}\n", r"over the budget simulation\.max_steps"),
    (SLOTTED + "estimator: {kernel_velocity: held}\n", r"unknown key estimator"),
]


def _run(capsys, tmp_path, argv):
    out = tmp_path / "out"
    status = main([*argv, "--out", str(out), "--no-figures", "--no-replay", "--quiet"]
                  if "--out" not in argv else argv)
    captured = capsys.readouterr()
    return status, captured, out


@pytest.mark.parametrize("text, message", SYNTAX + TYPES + VALUES + SLOTTED_ROWS,
                         ids=[f"{i:03d}" for i in range(len(SYNTAX + TYPES + VALUES
                                                            + SLOTTED_ROWS))])
def test_bad_scenario_file_exits_2_naming_the_key(text, message, tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    status, captured, out = _run(capsys, tmp_path, ["--scenario", str(path)])
    assert status == 2, captured.err
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("invalid input: "), captured.err
    assert re.search(message, lines[0]), lines[0]
    assert "Traceback" not in captured.err and not out.exists()
    assert not list(tmp_path.glob(".out.staging-*"))


def _binary(path):
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00")


def _latin1(path):
    path.write_bytes("name: caf\xe9\n".encode("latin-1"))


FILE_ROWS = [
    (_binary, r"is a binary file, not YAML text"),
    (_latin1, r"is not UTF-8 text"),
    (lambda path: path.write_text("x" * (2 << 20)), r"is 2097152 bytes; a configuration file "
                                                    r"is at most 1048576 bytes"),
    (lambda path: path.mkdir(), r"is a directory, not a YAML file"),
    (lambda path: None, r"does not exist"),
]


@pytest.mark.parametrize("make, message", FILE_ROWS, ids=[m for _, m in FILE_ROWS])
def test_unreadable_scenario_files_exit_2(make, message, tmp_path, capsys):
    path = tmp_path / "scenario.yaml"
    make(path)
    status, captured, out = _run(capsys, tmp_path, ["--scenario", str(path)])
    assert status == 2 and re.search(message, captured.err), captured.err
    assert "Traceback" not in captured.err and not out.exists()


CLI_ROWS = [
    (["--set", "controller.epsilon"], r"--set 'controller\.epsilon' must be KEY=VALUE"),
    (["--set", "=0.1"], r"--set '=0\.1' must be KEY=VALUE"),
    (["--set", "controller.epsilonn=0.1"], r"unknown key controller\.epsilonn"),
    (["--set", "controller.epsilon=0.7"], r"controller\.epsilon = 0\.7 is outside"),
    (["--set", "controller.natural_frequency=fast"],
     r"controller\.natural_frequency = 'fast' must be a number"),
    (["--set", "trajectory.legs[7].duration=1"], r"--set trajectory\.legs\[7\]\.duration: there "
                                                 r"is no entry \[7\] here"),
    (["--set", "a..b=1"], r"--set 'a\.\.b' is not a dotted key"),
    (["--set", "controller.kind=[robust"], r"--set controller\.kind: the value '\[robust' is "
                                           r"not YAML"),
    (["--set", "controller.period.x=1"], r"--set controller\.period\.x: 'x' is inside a value "
                                         r"that is not a mapping"),
    (["--scenario-text", "controller: {kind: pd, kind: pd}"], r"duplicate key 'kind'"),
    (["--scenario-text", "controller: [1"], r"invalid YAML"),
    (["--scenario", "a.yaml", "--scenario-text", "name: b"],
     r"invalid arguments: argument --scenario-text: not allowed with argument --scenario"),
    (["--workers", "2"], r"invalid arguments: unrecognized arguments: --workers 2"),
]


@pytest.mark.parametrize("argv, message", CLI_ROWS, ids=[m for _, m in CLI_ROWS])
def test_bad_flags_exit_2_naming_the_flag(argv, message, tmp_path, capsys):
    try:
        status, captured, out = _run(capsys, tmp_path, argv)
    except SystemExit as exit_:  # argparse's own refusals
        status, captured, out = exit_.code, capsys.readouterr(), tmp_path / "out"
    assert status == 2, captured
    assert re.search(message, captured.err), captured.err
    assert "Traceback" not in captured.err and not out.exists()


def _file(tmp_path):
    path = tmp_path / "taken"
    path.write_text("a file")
    return path


def _occupied(tmp_path):
    path = tmp_path / "previous_run"
    path.mkdir()
    (path / "metrics.json").write_text("{}")
    return path


OUT_ROWS = [
    (lambda tmp_path: "", r"--out = '' must name a directory"),
    (lambda tmp_path: ".", r"--out = '\.' must name a directory \(not the working directory"),
    (_file, r"--out = '.*taken' is an existing file, not a directory"),
    (_occupied, r"--out = '.*previous_run' already holds files of another run; choose a new "
                r"directory or pass --overwrite"),
    (lambda tmp_path: "/proc/singularity_crossing_out", r"--out = '/proc/singularity_crossing_out' "
                                                        r"cannot be written"),
    (lambda tmp_path: _file(tmp_path) / "inside", r"cannot be written"),
]


@pytest.mark.parametrize("make, message", OUT_ROWS, ids=[m for _, m in OUT_ROWS])
def test_bad_output_locations_are_refused_before_the_run(make, message, tmp_path, capsys):
    out = make(tmp_path)
    status = main(["--out", str(out), "--no-figures", "--no-replay", "--quiet"])
    captured = capsys.readouterr()
    assert status == 2 and re.search(message, captured.err), captured.err
    assert "Traceback" not in captured.err and captured.out == ""


def test_the_corpus_is_large_enough():
    rows = SYNTAX + TYPES + VALUES + SLOTTED_ROWS + FILE_ROWS + CLI_ROWS + OUT_ROWS
    assert len(rows) >= 150
