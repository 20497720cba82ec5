"""The scenario: every number of a run, as frozen dataclasses. Configuration is data.

Every field carries its unit, a one-line doc and its check in ``metadata``; `scenarios.io`
validates a TOML document against these fields once, at the edge, and the scenario reference
in the README is generated from them (``teleobs keys``). The defaults are the paper's noise-free,
nominal case (Section 4.3.1); the presets under ``presets/`` spell every value out.

Length symbols: ``n`` joints, ``m`` task axes, ``p`` inertial parameters, ``nx = 2n + m + p``
EAOB states, ``g`` gravity components (2 planar, 3 URDF); ``?``: the value may also be empty.
Gain "matrices" are given by their diagonals; covariances either by their diagonal or as a full
symmetric matrix (a list of rows).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..channel.coupling import METHODS
from ..channel.network import JITTER_MODELS, LOSS_MODELS, MISSING, ORDERS
from ..channel.profiles import PROFILES
from ..controllers import MASTER_LAWS
from ..interaction import ENVIRONMENTS, OPERATORS
from ..model.registry import BACKENDS, ROBOTS, SHIPPED
from ..observers import DISCRETISATIONS, OBSERVERS
from ..observers import momentum as _momentum
from ..observers.cartesian import MAPS as CARTESIAN_MAPS
from ..observers.eaob import FORMS as EAOB_FORMS


def param(default: Any, unit: str, doc: str, check: str = "any", length: str | None = None,
          choices: tuple[str, ...] | None = None) -> Any:
    """A scenario field: default, unit, doc and check (see `scenarios.io.check_value`).

    ``check``: ``"any"``, ``"positive"``, ``"nonneg"``, ``"int>0"``, ``"int>=0"``, ``"choice"``,
    ``"text"``, ``"psd"`` (covariance, positive semi-definite), ``"pd"`` (positive definite),
    ``"probability"`` (0 ≤ x < 1), ``"gate"`` (0 < x ≤ 1).
    ``length``: the vector length symbol (``"n"``, ``"m"``, ``"p"``, ``"nx"``) or None (scalar).
    """
    meta = {"unit": unit, "doc": doc, "check": check, "length": length, "choices": choices}
    return field(default=default, metadata=meta)


def section(cls: type) -> Any:
    """A nested section with its own defaults."""
    return field(default_factory=cls)


Vec = tuple[float, ...]
Cov = tuple[float, ...] | tuple[tuple[float, ...], ...]


ROBOT_KINDS = tuple(ROBOTS)
ROBOT_NAMES = ("", *SHIPPED)


@dataclass(frozen=True, kw_only=True)
class RobotConfig:
    """The true arms (master and slave are the same robot; the slave may carry a payload)."""

    kind: str = param("planar2r", "-", "planar2r: the paper's 2-link arm; urdf: any serial arm "
                      "with revolute joints, through Pinocchio (robot.name or robot.urdf)",
                      "choice", choices=ROBOT_KINDS)
    name: str = param("", "-", "a shipped robot for kind = urdf: panda (7 joints), ur5 (6)",
                      "choice", choices=ROBOT_NAMES)
    urdf: str = param("", "-", "path of a URDF file for kind = urdf (instead of robot.name)",
                      "text")
    urdf_sha256: str = param("", "-", "SHA-256 of robot.urdf's content: recorded when the "
                             "scenario is loaded (a run's scenario.toml carries it), checked "
                             "when given (a changed file is refused)", "text")
    tool_frame: str = param("", "-", "URDF frame whose origin is the end effector (default: "
                            "the shipped robot's tool frame)", "text")
    task_axes: tuple[int, ...] = param((0, 1, 2), "-", "world axes (0 x, 1 y, 2 z) of the "
                                       "end-effector position and force, kind = urdf",
                                       "axes")
    payload_offset: Vec = param((0.0, 0.0, 0.0), "m", "kind = urdf: where the payload's point "
                                "mass sits in the tool frame", "any", "3")
    link_lengths: Vec = param((1.0, 1.0), "m", "planar2r: link lengths l1, l2", "positive", "2")
    theta: Vec = param((1.0, 2.0), "kg·m², kg", "true inertial parameters θ of both arms: "
                       "planar2r [m1 l1², m2 l2²]; urdf [payload mass]", "theta", "p")
    slave_theta: Vec = param((), "as θ", "the slave's true θ when it differs from the master's "
                             "(e.g. a grasped payload); empty: robot.theta", "theta", "p?")
    gravity: Vec = param((0.0, 0.0), "m/s²", "gravity acceleration in world axes: planar2r in the "
                         "arms' plane ((0, 0) is the paper's horizontal plane), urdf 3-D "
                         "((0, 0, -9.81) upright)", "any", "g")
    q0: Vec = param((0.0, 0.0), "rad", "initial joint positions of both arms", "any", "n")
    v0: Vec = param((0.0, 0.0), "rad/s", "initial joint velocities of both arms", "any", "n")


@dataclass(frozen=True, kw_only=True)
class PlantConfig:
    """How the true arms are integrated between samples."""

    substeps: int = param(2, "-", "RK4 steps per sample period (torque held)", "int>0")


@dataclass(frozen=True, kw_only=True)
class OperatorConfig:
    """The operator: a force source (the paper's step through ω²/(s + ω)²), or a hand of mass,
    stiffness and damping tracking a path of the end effector."""

    kind: str = param("force", "-", "force: the paper's filtered step (amplitude, bandwidth); "
                      "impedance: f_h = K (z_ref − Z_m) + B (ż_ref − Ż_m) − m_h Z̈_m along "
                      "operator.path",
                      "choice", choices=tuple(OPERATORS))
    amplitude: Vec = param((2.0, 2.0), "N", "force: step height per task axis", "any", "m")
    bandwidth: float = param(2.0, "rad/s", "force: filter bandwidth ω", "positive")
    stiffness: float = param(200.0, "N/m", "impedance: the hand's stiffness K", "nonneg")
    damping: float = param(10.0, "N·s/m", "impedance: the hand's damping B", "nonneg")
    mass: float = param(0.0, "kg", "impedance: the hand's mass m_h, moving with the end effector "
                        "(its weight is the person's)", "nonneg")
    path: tuple[tuple[float, ...], ...] = param(
        (), "s, m", "impedance: waypoints [[t, z…], …] of z_ref (times increasing, linear in "
        "between, held before the first and after the last); empty: hold the start position",
        "path")


@dataclass(frozen=True, kw_only=True)
class EnvironmentConfig:
    """What the slave touches: a spring f_e = k (Z_s − rest), or a wall."""

    kind: str = param("spring", "-", "spring: f_e = k (Z_s − rest) on every axis; wall: "
                      "f_e = k max(0, (Z_s − rest)·normal) normal, a surface through rest",
                      "choice", choices=tuple(ENVIRONMENTS))
    stiffness: float = param(5.0, "N/m", "spring stiffness k", "nonneg")
    rest: Vec = param((1.0, 1.0), "m", "spring anchor (zero-force position), or a point of the "
                      "wall", "any", "m")
    normal: Vec = param((), "-", "wall: unit normal pointing into the wall (m entries)", "any",
                        "m?")


@dataclass(frozen=True, kw_only=True)
class SensorConfig:
    """The joint position sensors of both arms: y = q + η."""

    noise_variance: float = param(0.0, "rad²", "variance of η per sample and joint", "nonneg")
    dropout: float = param(0.0, "-", "probability that a sample (every joint) is missing; it "
                           "arrives as NaN and the observers predict only", "probability")
    outlier_probability: float = param(0.0, "-", "probability that a joint's sample is replaced "
                                       "by q ± outlier_scale·σ (needs noise_variance > 0)",
                                       "probability")
    outlier_scale: float = param(100.0, "σ", "distance of an outlier from q, in noise standard "
                                 "deviations", "positive")
    resolution: float = param(0.0, "rad", "encoder quantisation step: y is rounded to a "
                              "multiple of it (0: none; 9.6e-5 is a 16-bit encoder)", "nonneg")


@dataclass(frozen=True, kw_only=True)
class ModelConfig:
    """What the observers and controllers believe about the arms."""

    theta_scale: float = param(1.0, "-", "every model's initial θ̂ as a multiple of the true θ "
                               "(1.2 is the paper's 20% variation; 0 for a payload the model does "
                               "not know)", "nonneg")
    backend: str = param("closed-form", "-", "planar2r dynamics: closed-form, or pinocchio (on "
                         "a URDF of the paper's arm built by teleobs)", "choice",
                         choices=BACKENDS)


@dataclass(frozen=True, kw_only=True)
class MasterGainsConfig:
    """Master force controller (13), diagonal gains."""

    K_mc: Vec = param((0.5, 0.5), "rad/(N·m)", "proportional force gain", "nonneg", "n")
    K_mic: Vec = param((1.4, 1.4), "rad/(N·m·s)", "integral force gain", "nonneg", "n")
    K_md: Vec = param((200.0, 200.0), "1/s", "velocity gain", "nonneg", "n")
    K_mp: Vec = param((5000.0, 5000.0), "1/s²", "position gain", "nonneg", "n")
    q_ref: Vec | str = param((), "rad", "joint configuration the master is held about "
                             "((13a): a_m = −K_md v̂ + K_mp (q_ref + q_f − q̂)); \"start\": "
                             "robot.q0; empty: zero, as in the paper", "qref", "n?")
    law: str = param("joint", "-", "joint: the paper's (11), (13), the force error through Jᵀ "
                     "to a joint offset; task: task-space admittance, the end-effector reference "
                     "moved by the force error and followed by damped least squares "
                     "(controllers.master_task)", "choice", choices=tuple(MASTER_LAWS))
    K_tc: float = param(0.04, "m/N", "law = task: proportional force gain (every task axis)",
                        "nonneg")
    K_tic: float = param(0.3, "m/(N·s)", "law = task: integral force gain (every task axis)",
                         "nonneg")
    dls_damping: float = param(0.05, "m", "law = task: damping λ of the resolved-rate step "
                               "Jᵀ (J Jᵀ + λ² I)⁻¹ Δx", "positive")
    task_speed: float = param(1.0, "m/s", "law = task: the end-effector reference moves at "
                              "most this fast", "positive")


@dataclass(frozen=True, kw_only=True)
class SlaveGainsConfig:
    """Slave position controller (14), diagonal gains."""

    K_sd: Vec = param((40.0, 40.0), "1/s", "velocity gain", "nonneg", "n")
    K_sp: Vec = param((400.0, 400.0), "1/s²", "position gain", "nonneg", "n")


@dataclass(frozen=True, kw_only=True)
class ControllerConfig:
    """Both controllers."""

    master: MasterGainsConfig = section(MasterGainsConfig)
    slave: SlaveGainsConfig = section(SlaveGainsConfig)


_Q_M = (1e-10, 1e-10, 1e-10, 1e-10, 0.3, 0.3, 0.025, 0.025)
_P0_M = (1e-4, 1e-4, 1e-4, 1e-4, 1.0, 1.0, 1e-2, 1e-2)


@dataclass(frozen=True, kw_only=True)
class EaobMasterConfig:
    """EAOB tuning on the master; state [q, v, f_h, θ]."""

    Q: Cov = param(_Q_M, "state units²/s", "process noise (intensity for kalman-bucy and "
                   "cd-ekf, per-sample covariance for discrete)", "psd", "nx")
    R: Cov = param((1e-7, 1e-7), "rad²·s", "measurement noise (intensity; per-sample "
                   "covariance for discrete)", "pd", "n")
    P0: Cov = param(_P0_M, "state units²", "initial state covariance", "psd", "nx")
    f0: Vec = param((0.0, 0.0), "N", "initial force estimate", "any", "m")


@dataclass(frozen=True, kw_only=True)
class EaobSlaveConfig:
    """EAOB tuning on the slave; state [q, v, f_e, θ]."""

    Q: Cov = param((1e-10, 1e-10, 1e-10, 1e-10, 5.0, 5.0, 3.0, 3.0), "state units²/s",
                   "process noise (as on the master)", "psd", "nx")
    R: Cov = param((1e-7, 1e-7), "rad²·s", "measurement noise (as on the master)", "pd", "n")
    P0: Cov = param((1e-4, 1e-4, 1e-4, 1e-4, 5.0, 5.0, 5.0, 5.0), "state units²",
                    "initial state covariance", "psd", "nx")
    f0: Vec = param((0.0, 0.0), "N", "initial force estimate", "any", "m")


@dataclass(frozen=True, kw_only=True)
class EaobConfig:
    """Extended Active Observer on both sides."""

    discretisation: str = param("cd-ekf", "-", "how (18) runs on samples: "
                                + ", ".join(DISCRETISATIONS), "choice", choices=DISCRETISATIONS)
    substeps: int = param(2, "-", "RK4 steps per sample period for the filter ODEs", "int>0")
    gate: float = param(0.99, "-", "innovation gate: a sample whose normalised innovation "
                        "squared exceeds the chi²(n) quantile at this probability is rejected "
                        "(predict only); 1 turns the gate off", "gate")
    form: str = param("standard", "-", "how the covariance is carried: standard (P) or sqrt "
                      "(its Cholesky factor, positive definite by construction; needs a "
                      "positive-definite P0; the reference engine runs it)", "choice",
                      choices=EAOB_FORMS)
    order: int = param(1, "-", "order S of the active state (5)-(6): 1 a random walk on f (the "
                       "paper's); 2, 3 add ḟ, f̈ as states, Q's force entries then the "
                       "intensity q of the S-th derivative (discrete: q = Q / dt, so that the "
                       "per-sample noise at S = 1 is Q) and P0's also each derivative's prior",
                       "int>0")
    theta_min: Vec = param((), "as θ", "lower bounds of θ̂ on both sides, kept by an estimate "
                           "projection at the end of each step (the force estimate moves with "
                           "it); empty: none, the paper's (a θ̂ ≤ 0 then stops the run)",
                           "theta", "p?")
    theta_max: Vec = param((), "as θ", "upper bounds of θ̂ on both sides, kept as theta_min; "
                           "empty: none, the paper's", "theta", "p?")
    master: EaobMasterConfig = section(EaobMasterConfig)
    slave: EaobSlaveConfig = section(EaobSlaveConfig)


@dataclass(frozen=True, kw_only=True)
class NicosiaSideConfig:
    """Nicosia observer gains (20), diagonal."""

    K1: Vec = param((20.0, 20.0), "1/s", "position-error gain K1", "positive", "n")
    K2: Vec = param((200.0, 200.0), "N·m/rad", "velocity-error gain K2", "positive", "n")


@dataclass(frozen=True, kw_only=True)
class NicosiaConfig:
    """Nicosia observer on both sides (nominal θ, no adaptation)."""

    substeps: int = param(2, "-", "RK4 steps per sample period for (20)", "int>0")
    master: NicosiaSideConfig = section(NicosiaSideConfig)
    slave: NicosiaSideConfig = section(NicosiaSideConfig)


@dataclass(frozen=True, kw_only=True)
class EsoConfig:
    """Linear extended-state observer on both sides (`observers.eso`; nominal θ)."""

    order: int = param(1, "-", "order S of the force chain: 1 (constant torque) or 2 (ramp)",
                       "int>0")
    bandwidth: float = param(50.0, "rad/s", "ω: every pole of the estimation error at −ω (the "
                             "arm linearised at robot.q0, gravity's stiffness neglected); a "
                             "step's t50 is 2.674/ω (S = 1), "
                             "1.392/ω with a 35% overshoot (S = 2)", "positive")
    substeps: int = param(2, "-", "RK4 steps per sample period", "int>0")


@dataclass(frozen=True, kw_only=True)
class MomentumConfig:
    """Generalized-momentum observer on both sides (`observers.momentum`; nominal θ)."""

    gain: float = param(50.0, "1/s", "ω: r = ω/(s + ω) τ_ext (order 1, a step's t50 ln2/ω) or "
                        "ω²/(s + ω)² τ_ext (order 2, t50 1.678/ω), every joint", "positive")
    order: int = param(1, "-", "order of the momentum filter: 1 or 2", "int>0")
    discretisation: str = param("exact", "-", "exact (for the torque held over a sample) or "
                                "euler", "choice", choices=_momentum.DISCRETISATIONS)
    velocity_source: str = param("eso", "-", "where q, v come from: the q̂, v̂ of eso, "
                                 "nicosia or eaob (each as its own section says), or "
                                 "difference (the samples and their low-passed backward "
                                 "difference: unusable at σ² = 1e-5, README)", "choice",
                                 choices=_momentum.SOURCES)
    velocity_cutoff: float = param(50.0, "rad/s", "difference: the low-pass ω_v of the "
                                   "backward difference", "positive")


@dataclass(frozen=True, kw_only=True)
class StaSideConfig:
    """Super-twisting gains of one side, the same on every joint."""

    alpha: float = param(25.0, "rad/s²", "α: bounds the unknown acceleration (M⁻¹ τ_ext "
                         "included) for the sliding mode", "positive")
    lam: float = param(7.5, "rad^½/s", "λ: the |e|^½ sgn(e) gain of q̂̇", "positive")


@dataclass(frozen=True, kw_only=True)
class StaConfig:
    """Super-twisting observer on both sides (`observers.sta`, Daly and Wang 2014; nominal θ);
    the gains' defaults are ilVecc's 2-DOF master's at 1 ms (its slave's: α = 16.5, λ = 3)."""

    cutoff: float = param(44.0, "rad/s", "ω_c of the equivalent injection's low-pass "
                          "ω_c³/(s + ω_c)³ (t50 ≈ 2.674/ω_c once sliding)", "positive")
    substeps: int = param(10, "-", "explicit Euler steps per sample period (1, as written, "
                          "chatters: README)", "int>0")
    master: StaSideConfig = section(StaSideConfig)
    slave: StaSideConfig = section(StaSideConfig)


@dataclass(frozen=True, kw_only=True)
class UkfConfig:
    """The unscented EAOB's sigma points (`observers.ukf`; its tuning is the eaob section's)."""

    alpha: float = param(0.5, "-", "spread α of the sigma points (at ±α√(nx + κ) σ)",
                         "positive")
    beta: float = param(2.0, "-", "β: prior knowledge of the distribution (2: Gaussian)",
                        "nonneg")
    kappa: float = param(0.0, "-", "κ: secondary spread; α²(nx + κ) must be > 0", "any")


@dataclass(frozen=True, kw_only=True)
class CartesianConfig:
    """How the observers that estimate joint torques (nicosia, eso, momentum, sta) turn them
    into end-effector forces, ``f = J⁻ᵀ τ`` (`observers.cartesian`; the EAOB and eaob-ukf
    estimate f itself: their map is native)."""

    map: str = param("dls", "-", "dls: damped least squares near singularities (how much is "
                     "in metrics.json); exact: J⁻ᵀ everywhere (a run through a singularity "
                     "diverges)", "choice", choices=CARTESIAN_MAPS)
    singular_threshold: float = param(0.05, "m", "σ_min(J) below which J⁻ᵀ is damped",
                                      "positive")
    damping: float = param(0.05, "m", "largest damping λ of J⁻ᵀ (0: the exact inverse)",
                           "nonneg")


@dataclass(frozen=True, kw_only=True)
class ChannelConfig:
    """The network between the two sides, the same model in each direction
    (`channel.network`); a profile sets several keys at once, any key given overrides it."""

    profile: str = param("ideal", "-", "network profile: " + ", ".join(PROFILES) + " (teleobs "
                         "keys channel; README, Delay); ideal is the paper's channel", "choice",
                         choices=tuple(PROFILES))
    delay: tuple[float, float] = param((0.0, 0.0), "s", "one-way delay: a number, or "
                                       "[forward, backward] (master → slave, slave → master)",
                                       "delay")
    jitter: float = param(0.0, "s", "delay jitter: uniform half-width, or normal σ (truncated at "
                          "±3σ); the delay is never below 0", "nonneg")
    jitter_model: str = param("uniform", "-", "uniform or normal", "choice",
                              choices=JITTER_MODELS)
    loss: float = param(0.0, "-", "probability that a packet is lost (the mean, for "
                        "gilbert-elliott)", "probability")
    loss_model: str = param("bernoulli", "-", "bernoulli (independent) or gilbert-elliott "
                            "(bursts)", "choice", choices=LOSS_MODELS)
    burst_length: float = param(1.0, "packets", "gilbert-elliott: mean length of a burst of "
                                "lost packets (>= 1)", "positive")
    order: str = param("fifo", "-", "fifo: a packet never overtakes an earlier one (the queue "
                       "adds delay); allow: reordering happens", "choice", choices=ORDERS)
    buffer: float = param(0.0, "s", "play-out delay of a jitter buffer: a packet is used at its "
                          "send time + buffer, later ones count as lost (0: no buffer)",
                          "nonneg")
    missing: str = param("hold", "-", "a period without a new packet: hold the last one, or "
                         "zero (zero-fill; the default with method = wave)", "choice",
                         choices=MISSING)
    method: str = param("none", "-", "coupling over the channel: none (the paper's signals as "
                        "they are), wave (wave variables), tdpa (time-domain passivity); "
                        "README, Delay", "choice", choices=tuple(METHODS))
    wave_impedance: Vec = param((), "N·m·s/rad", "wave: the wave impedance b per joint (empty: "
                                "1 on every joint)", "positive", "n?")
    max_damping: float = param(0.0, "N·m·s/rad", "tdpa: most damping its passivity controllers "
                               "may add (master α <= it, slave β <= 1/it; a saturated sample is "
                               "counted); 0: no limit", "nonneg")
    drift_correction: float = param(0.0, "s", "wave: send the wave integrals and give back what "
                                    "lost packets took, within the energy sent, over this time "
                                    "(>= dt); 0: off", "nonneg")


@dataclass(frozen=True, kw_only=True)
class LimitsConfig:
    """When a run counts as diverged (non-finite values and a covariance that is no longer
    positive definite always do) or as unsettled."""

    max_speed: float = param(1000.0, "rad/s", "largest true or estimated joint speed",
                             "positive")
    max_force: float = param(1e4, "N", "largest estimated force on any axis", "positive")
    max_innovation: float = param(0.5, "rad", "a sample with |y − q̂| above this on any joint "
                                  "fails the innovation test (so does a gated-out sample)",
                                  "positive")
    max_failed_samples: int = param(100, "-", "consecutive samples failing the innovation test "
                                    "that count as divergence", "int>0")
    settle_window: float = param(1.0, "s", "final window judged for settling (from dt to "
                                 "duration; the default judges the whole of a shorter run)",
                                 "positive")
    settle_tolerance: float = param(0.03, "-", "a completed run is 'unsettled' when the mean "
                                    "of f_h − f̂_e over the final window exceeds this fraction "
                                    "of max |f_h| on an axis (of 1 N where f_h is 0)", "positive")
    oscillation: float = param(0.01, "-", "a completed run over a network channel (or with a "
                               "coupling method) still oscillates, and is 'unsettled', when the "
                               "RMS of the slave's joint speed over the final window exceeds "
                               "this fraction of its peak", "positive")
    excitation_window: float = param(1.0, "s", "window σ of Theorem 1's excitation integral "
                                     "(theta_excitation; from dt to duration, but the "
                                     "default)", "positive")
    excitation_threshold: float = param(0.01, "(rad/s²)²·s", "θ counts as not excited enough "
                                        "to be identifiable on a side whose theta_excitation "
                                        "falls below this after the first window (the paper's "
                                        "runs stay above 0.1)", "positive")
    max_samples: int = param(5_000_000, "-", "most samples (duration / dt + 1) a run may "
                             "have, checked before it starts; the paper's arm needs 832 bytes "
                             "of memory a sample (5e6: about 4.4 GB)", "int>0")
    max_steps: int = param(100_000_000, "-", "most integration steps a run may take, "
                           "samples × (plant.substeps + the observer's substeps), checked "
                           "before it starts", "int>0")


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One complete, reproducible teleoperation run."""

    name: str = param("custom", "-", "preset id or a name of your choosing", "text")
    description: str = param("", "-", "one line shown by `teleobs list`", "text")
    duration: float = param(10.0, "s", "simulated time", "positive")
    dt: float = param(1e-3, "s", "sample period Ts of sensors, observers and controllers",
                      "positive")
    seed: int = param(0, "-", "seed of the run's numpy Generator (sensor noise)", "int>=0")
    observer: str = param("eaob", "-", "observer on both sides: " + ", ".join(OBSERVERS),
                          "choice", choices=tuple(OBSERVERS))
    robot: RobotConfig = section(RobotConfig)
    plant: PlantConfig = section(PlantConfig)
    operator: OperatorConfig = section(OperatorConfig)
    environment: EnvironmentConfig = section(EnvironmentConfig)
    sensor: SensorConfig = section(SensorConfig)
    model: ModelConfig = section(ModelConfig)
    controller: ControllerConfig = section(ControllerConfig)
    eaob: EaobConfig = section(EaobConfig)
    nicosia: NicosiaConfig = section(NicosiaConfig)
    eso: EsoConfig = section(EsoConfig)
    momentum: MomentumConfig = section(MomentumConfig)
    sta: StaConfig = section(StaConfig)
    ukf: UkfConfig = section(UkfConfig)
    cartesian: CartesianConfig = section(CartesianConfig)
    channel: ChannelConfig = section(ChannelConfig)
    limits: LimitsConfig = section(LimitsConfig)


def dimensions(n: int, m: int, p: int, g: int) -> dict[str, int]:
    """Values of the length symbols: ``n`` joints, ``m`` task axes, ``p`` parameters, ``g``
    gravity components, ``nx`` EAOB states; a symbol with ``?`` may also be empty."""
    return {"n": n, "m": m, "p": p, "nx": 2 * n + m + p, "g": g, "2": 2, "3": 3}


__all__ = [name for name in dir() if name.endswith("Config")] + [
    "ROBOT_KINDS", "ROBOT_NAMES", "Scenario", "dimensions"]
