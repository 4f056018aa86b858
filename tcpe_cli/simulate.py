"""The sample-data simulator: the pendulum experiment of Solav, Rubin & Wolf (2014), section 3.

A rigid pendulum swings about a horizontal axis. Markers 1-2 (``AXIS1``, ``AXIS2``) sit on the
axis line, markers 3-4 (``ROD1``, ``ROD2``) on the rod, and markers 5-11 (``SOFT1`` ... ``SOFT7``)
at random places on a soft silicone implant (300 ml, a hemispherical dome) fixed by its base to
the rod's end. Each trial starts with the pendulum hanging at rest (the reference configuration),
a hand lifts it to the trial's initial amplitude on the positive side and lets go; then, for each
cycle, it swings freely through the negative side and on the positive side the hand stops it
before it reaches its highest point and pushes it back (a short, large deceleration and
acceleration), which is what deforms the implant most.

The physical model
------------------
Pendulum (rigid, one degree of freedom, the implant's reaction on it neglected)::

    theta'' = -(g / L) sin(theta) - c theta' + alpha_hand(t)

with ``L`` the equivalent length of the physical pendulum and ``c`` a small viscous damping. The
hand's pulse is ``alpha_hand = -A sin^2(pi (t - t_c) / T)`` for ``t_c <= t <= t_c + T``, started
when the pendulum has climbed a trial-random fraction of the way to the top it would reach, with
``A`` chosen so that it comes back with the speed to reach the trial's amplitude on the free side.

Soft markers: the implant under each marker is a damped spring-mass attached to the rigid body at
the marker's rest position ``p``. Its displacement ``u`` from that position, in the body frame,
obeys the rotating-frame equation (``Omega = theta' a``, ``alpha = theta'' a``, ``a`` the axis)::

    u'' + 2 zeta w u' + w^2 u = g_b(theta) - g_b(0)
                                - alpha x (p + u) - Omega x (Omega x (p + u)) - 2 Omega x u'

driven by the gravitational acceleration in the body frame less the acceleration of the
attachment at that point (the spring is at rest, preloaded by gravity, when the pendulum hangs
still, so the first frame is the reference configuration). The natural frequency ``w / 2 pi``
falls from ``f_rim`` at the implant's base, where it is fixed to the rod (markers there follow
the rod), to ``f_apex`` at its top (the floppiest part), so the artefact, ``|u| ~ load / w^2``,
grows with the distance from the attachment; each marker's frequency also scatters a little
(the implant is not uniform), so neighbouring markers ring out of phase after a push. While the
pendulum swings freely the implant is nearly unloaded along the swing (it falls with the rod);
the hand's pulse loads it with several g, which is where the large deformations come from.
Position noise (Gaussian, ``noise_mm`` root-mean-square in 3D) is added to every marker.

Both are integrated together with the classical Runge-Kutta method at a fixed step
(``substeps`` steps per frame). Everything random comes from ``numpy.random.default_rng``
generators seeded by the trial's seed (dynamics, noise, gaps) and by the rig's ``layout_seed``
(where the markers sit on the implant, the same for every trial, as in the experiment): the same
call gives bit-identical arrays.

References
----------
Solav D, Rubin MB, Wolf A (2014). Soft tissue artifact compensation using triangular Cosserat
point elements (TCPEs). International Journal of Engineering Science 85, 1-9, section 3.
https://doi.org/10.1016/j.ijengsci.2014.07.001
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import OutputError
from .trial import Trial

__all__ = [
    "LABELS",
    "RIGID_LABELS",
    "SOFT_LABELS",
    "PendulumRig",
    "sample_trial",
    "simulate_trial",
    "write_sample_data",
]

RIGID_LABELS: tuple[str, ...] = ("AXIS1", "AXIS2", "ROD1", "ROD2")
SOFT_LABELS: tuple[str, ...] = tuple(f"SOFT{k}" for k in range(1, 8))
LABELS: tuple[str, ...] = RIGID_LABELS + SOFT_LABELS

_G = 9810.0  # mm/s^2


@dataclass(frozen=True)
class PendulumRig:
    """Geometry and material of the simulated rig (the same rig for every trial).

    Lengths in mm, frequencies in Hz, angles in degrees. The body frame has its origin on the
    pendulum axis at the rod, x along the axis (marker 1 -> marker 2), z up when the pendulum
    hangs at rest; the rod hangs along -z and a positive angle swings it towards +y.

    Attributes
    ----------
    pivot : (3,) lab position of the body frame's origin, mm (lab z is up).
    yaw : the axis's heading in the lab, degrees from lab x about lab z.
    axis_markers : body x of markers 1 and 2 (on the axis line), mm.
    rod_markers : (2, 3) body positions of markers 3 and 4 on the rod, mm.
    attachment : distance from the axis to the base of the implant, mm.
    dome_radius : radius of the hemispherical implant, mm (52.3 mm holds 300 ml).
    equivalent_length : the physical pendulum's equivalent simple-pendulum length, mm.
    damping : viscous damping c of the swing, 1/s.
    f_rim, f_apex : natural frequency of the implant under a marker at its base and at its top,
        Hz: ``f_rim^(1 - s) f_apex^s`` for ``s = (height / radius)^profile``.
    profile : how the softness grows with height (above 1: the lower part stays stiff).
    scatter : log-normal spread of the markers' natural frequencies (local material, folds).
    zeta : damping ratio of the implant.
    min_height : lowest marker height above the base, as a fraction of the radius.
    marker_spacing : least distance between two markers on the implant, mm (14 mm markers).
    layout_seed : seed of where the seven markers sit on the implant and of their scatter.
    catch : range of the fraction of its climb after which the hand catches the pendulum.
    push_duration : range of the duration of the hand's stop-and-push pulse, s.
    """

    pivot: tuple[float, float, float] = (0.0, 0.0, 1350.0)
    yaw: float = 20.0
    axis_markers: tuple[float, float] = (-75.0, 75.0)
    rod_markers: tuple[tuple[float, float, float], ...] = ((24.0, 0.0, -260.0), (24.0, 0.0, -560.0))
    attachment: float = 760.0
    dome_radius: float = 52.3
    equivalent_length: float = 650.0
    damping: float = 0.04
    f_rim: float = 30.0
    f_apex: float = 6.5
    profile: float = 2.0
    scatter: float = 0.3
    zeta: float = 0.12
    min_height: float = 0.05
    marker_spacing: float = 18.0
    layout_seed: int = 33
    catch: tuple[float, float] = (0.5, 0.75)
    push_duration: tuple[float, float] = (0.16, 0.26)

    def _layout(self) -> tuple[np.ndarray, np.ndarray]:
        """(7, 3) rest positions (body frame, mm) and (7,) frequency factors of the soft markers."""
        rng = np.random.default_rng(self.layout_seed)
        n = len(SOFT_LABELS)
        while True:
            h = rng.uniform(self.min_height, 1.0, size=n)  # height / radius
            az = rng.uniform(0.0, 2 * np.pi, size=n)
            r = np.sqrt(1.0 - h * h)
            normals = np.stack([r * np.cos(az), r * np.sin(az), -h], axis=-1)
            gaps = np.linalg.norm(normals[:, None] - normals[None], axis=-1) * self.dome_radius
            if np.all(gaps[np.triu_indices(n, 1)] >= self.marker_spacing):
                break
        factors = np.exp(self.scatter * rng.standard_normal(n))
        centre = np.array([0.0, 0.0, -self.attachment])
        return centre + self.dome_radius * normals, factors

    def soft_positions(self) -> np.ndarray:
        """Rest positions of the seven soft markers: (7, 3) ndarray, body frame, mm.

        Uniform over the dome's surface (height above the base uniform, Archimedes), redrawn
        until every two markers are ``marker_spacing`` apart.
        """
        return self._layout()[0]

    def heights(self) -> np.ndarray:
        """(7,) ndarray, each soft marker's height above the implant's base over its radius."""
        return (-self.attachment - self.soft_positions()[:, 2]) / self.dome_radius

    def natural_frequencies(self) -> np.ndarray:
        """(7,) ndarray, Hz, each soft marker's natural frequency.

        ``f_rim^(1 - s) f_apex^s`` with ``s = (height / radius)^profile``, times the marker's
        log-normal scatter.
        """
        s = self.heights() ** self.profile
        return self.f_rim ** (1.0 - s) * self.f_apex**s * self._layout()[1]

    def rigid_positions(self) -> np.ndarray:
        """Positions of markers 1-4: (4, 3) ndarray, body frame, mm."""
        axis = [(x, 0.0, 0.0) for x in self.axis_markers]
        return np.array(axis + [tuple(p) for p in self.rod_markers], dtype=np.float64)

    def lab_rotation(self) -> np.ndarray:
        """(3, 3) ndarray, body frame at rest -> lab (the yaw about lab z)."""
        c, s = np.cos(np.radians(self.yaw)), np.sin(np.radians(self.yaw))
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rotation_x(theta: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations by theta (rad) about x."""
    c, s = np.cos(theta), np.sin(theta)
    R = np.zeros(np.shape(theta) + (3, 3))
    R[..., 0, 0] = 1.0
    R[..., 1, 1] = c
    R[..., 1, 2] = -s
    R[..., 2, 1] = s
    R[..., 2, 2] = c
    return R


def _min_jerk(tau: float) -> tuple[float, float, float]:
    """The minimum-jerk profile 10 t^3 - 15 t^4 + 6 t^5 and its first two derivatives.

    The hand's lift follows the minimum-jerk path of Flash & Hogan [1]_ (t clipped to [0, 1]).

    References
    ----------
    .. [1] T. Flash and N. Hogan, "The coordination of arm movements: an experimentally
           confirmed mathematical model", J. Neurosci. 5(7), 1688-1703 (1985).
           https://doi.org/10.1523/JNEUROSCI.05-07-01688.1985
    """
    tau = min(max(tau, 0.0), 1.0)
    return (
        tau**3 * (10 - 15 * tau + 6 * tau * tau),
        30 * tau * tau * (1 - tau) ** 2,
        60 * tau * (1 - tau) * (1 - 2 * tau),
    )


class _Hand:
    """The experimenter's hand: lift and release, then a stop-and-push pulse each cycle.

    The hand acts at frame times (the release is on a frame, a push starts on a frame), so that the
    Runge-Kutta steps never straddle a switch.
    """

    def __init__(self, rng: np.random.Generator, amplitude: float, rig: PendulumRig, rate: float):
        self.amplitude = amplitude  # rad
        self.g_over_l = _G / rig.equivalent_length
        self.t_rest = rng.uniform(0.2, 0.35)
        self.t_lift = rng.uniform(0.8, 1.1)
        self.release_frame = round((self.t_rest + self.t_lift + rng.uniform(0.2, 0.35)) * rate)
        self.rng = rng
        self.catch = rig.catch
        self.push_duration = rig.push_duration
        self.pulse: tuple[float, float, float] | None = None  # (start s, duration s, peak rad/s^2)
        self.n_pushes = 0
        self.armed = False  # True once it has swung through the free side since the last push
        self._next_push()

    def _next_push(self) -> None:
        self.catch_fraction = self.rng.uniform(*self.catch)
        self.duration = self.rng.uniform(*self.push_duration)
        self.target = self.amplitude * self.rng.uniform(0.9, 1.1)

    def guided(self, t: float) -> tuple[float, float, float]:
        """(theta, theta', theta'') the hand imposes before the release: rest, lift, hold."""
        x, v, a = _min_jerk((t - self.t_rest) / self.t_lift)
        return (
            self.amplitude * x,
            self.amplitude * v / self.t_lift,
            self.amplitude * a / self.t_lift**2,
        )

    def push(self, t: float) -> float:
        """The pulse's angular acceleration at time t, rad/s^2."""
        if self.pulse is None:
            return 0.0
        start, duration, peak = self.pulse
        if not start <= t <= start + duration:
            return 0.0
        return -peak * math.sin(math.pi * (t - start) / duration) ** 2

    def update(self, t: float, theta: float, omega: float) -> None:
        """Start a pulse when the climbing pendulum passes the catch angle; end it when done."""
        if self.pulse is not None:
            if t >= self.pulse[0] + self.pulse[1]:
                self.pulse = None
                self.n_pushes += 1
                self._next_push()
            return
        if theta < 0.0:
            self.armed = True
        if not self.armed or theta <= 0.0 or omega <= 0.0:
            return
        top = math.acos(max(-1.0, math.cos(theta) - omega**2 / (2 * self.g_over_l)))
        if theta < self.catch_fraction * top:
            return
        # The speed that carries it back to -target, and the pulse that turns omega into it.
        back = math.sqrt(2 * self.g_over_l * max(math.cos(theta) - math.cos(self.target), 0.0))
        gravity = self.g_over_l * math.sin(theta) * self.duration
        peak = 2.0 * max(omega + back - gravity, 0.0) / self.duration
        self.pulse = (t, self.duration, peak)
        self.armed = False


def _swing(
    hand: _Hand, rig: PendulumRig, n_cycles: int, rate: float, substeps: int
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate the pendulum and the implant (classical Runge-Kutta, fixed step).

    Returns
    -------
    theta : (n_frames,) ndarray, rad, the pendulum's angle at each frame.
    u : (n_frames, 7, 3) ndarray, mm, the soft markers' displacements in the body frame.
    """
    # Nothing drives the implant along the axis (body x), so only body y and z are integrated,
    # as (2, 7) arrays: row 0 is y, row 1 is z.
    rest = rig.soft_positions()[:, 1:].T  # mm
    k = (2 * np.pi * rig.natural_frequencies()) ** 2  # (7,) 1/s^2
    c = 2 * rig.zeta * np.sqrt(k)
    g_over_l = _G / rig.equivalent_length
    turn = np.array([[1.0], [-1.0]])  # (y, z) -> turn * (z, y) = -x cross (y, z)

    def rhs(t: float, guided: bool, theta: float, omega: float, u: np.ndarray, v: np.ndarray):
        if guided:  # the hand holds it on the min-jerk path (stiff tracking)
            ref, ref_v, ref_a = hand.guided(t)
            alpha = ref_a + 400.0 * (ref - theta) + 40.0 * (ref_v - omega)
        else:
            alpha = -g_over_l * math.sin(theta) - rig.damping * omega + hand.push(t)
        gravity = np.array([[-_G * math.sin(theta)], [_G * (1.0 - math.cos(theta))]])
        r = rest + u
        # g_b - g_b(0) - alpha x r - Omega x (Omega x r) - 2 Omega x v, alpha and Omega along x.
        a_u = gravity + turn * (alpha * r[::-1] + 2.0 * omega * v[::-1]) + omega * omega * r
        return alpha, a_u - c * v - k * u

    dt = 1.0 / (rate * substeps)
    theta, omega = 0.0, 0.0
    u = np.zeros_like(rest)
    v = np.zeros_like(rest)
    thetas, us = [theta], [u]
    max_frames = hand.release_frame + int(rate * 4.0 * (n_cycles + 1))
    for frame in range(max_frames):
        guided = frame < hand.release_frame
        for j in range(substeps):
            t = (frame * substeps + j) * dt
            h = dt / 2
            a1, b1 = rhs(t, guided, theta, omega, u, v)
            w2, v2 = omega + h * a1, v + h * b1
            a2, b2 = rhs(t + h, guided, theta + h * omega, w2, u + h * v, v2)
            w3, v3 = omega + h * a2, v + h * b2
            a3, b3 = rhs(t + h, guided, theta + h * w2, w3, u + h * v2, v3)
            w4, v4 = omega + dt * a3, v + dt * b3
            a4, b4 = rhs(t + dt, guided, theta + dt * w3, w4, u + dt * v3, v4)
            theta += dt / 6 * (omega + 2 * w2 + 2 * w3 + w4)
            omega += dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            u = u + dt / 6 * (v + 2 * v2 + 2 * v3 + v4)
            v = v + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
        thetas.append(theta)
        us.append(u)
        if frame + 1 >= hand.release_frame:
            was_done = hand.n_pushes >= n_cycles
            hand.update((frame + 1) / rate, theta, omega)
            if was_done and theta < 0.0 and omega >= 0.0:
                break  # the free side's extreme after the last push
    u_t = np.zeros((len(us), rest.shape[1], 3))
    u_t[:, :, 1:] = np.swapaxes(np.stack(us), 1, 2)
    return np.array(thetas), u_t


def simulate_trial(
    seed: int,
    *,
    n_cycles: int = 5,
    rate: float = 120.0,
    amplitude: float | None = None,
    noise_mm: float = 0.2,
    n_gaps: int = 0,
    substeps: int = 4,
    rig: PendulumRig | None = None,
) -> Trial:
    """Simulate one trial of the pendulum experiment.

    Parameters
    ----------
    seed : the trial's seed (the hand's timing and strength, the amplitude, noise and gaps).
    n_cycles : number of cycles, each a free swing through the negative side and a stop-and-push
        on the positive side; the trial ends at the free side's extreme after the last push.
    rate : frame rate, Hz.
    amplitude : initial amplitude, degrees; None draws it from the seed in [30, 40].
    noise_mm : root-mean-square length of the position noise of every marker, mm (Gaussian,
        ``noise_mm / sqrt(3)`` on each coordinate).
    n_gaps : number of short gaps (a soft marker missing for 3-8 frames) after the release.
    substeps : Runge-Kutta steps per frame.
    rig : the rig; None is ``PendulumRig()``.

    Returns
    -------
    Trial
        Labels ``LABELS`` (AXIS1, AXIS2, ROD1, ROD2, SOFT1 ... SOFT7); points
        (n_frames, 11, 3), mm, lab frame with z up, NaN in the gaps; ``first_frame`` 1. The first
        frame is the pendulum hanging at rest.

    Examples
    --------
    >>> trial = simulate_trial(1, n_cycles=1)
    >>> trial.labels[:3], trial.n_markers, trial.rate
    (('AXIS1', 'AXIS2', 'ROD1'), 11, 120.0)
    """
    if n_cycles < 1 or rate <= 0 or substeps < 1 or noise_mm < 0 or n_gaps < 0:
        raise ValueError(
            "expected n_cycles >= 1, rate > 0, substeps >= 1, noise_mm >= 0 and n_gaps >= 0, "
            f"found {n_cycles}, {rate}, {substeps}, {noise_mm} and {n_gaps}"
        )
    rig = PendulumRig() if rig is None else rig
    dynamics_rng, noise_rng, gap_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3)
    )
    if amplitude is None:
        amplitude = float(dynamics_rng.uniform(30.0, 40.0))
    hand = _Hand(dynamics_rng, math.radians(amplitude), rig, rate)
    theta, u = _swing(hand, rig, n_cycles, rate, substeps)

    body = np.concatenate(
        [np.broadcast_to(rig.rigid_positions(), (len(theta), 4, 3)), rig.soft_positions() + u],
        axis=1,
    )
    R = rig.lab_rotation() @ _rotation_x(theta)  # (n_frames, 3, 3) body -> lab
    points = np.asarray(rig.pivot, dtype=np.float64) + np.einsum("fij,fnj->fni", R, body)
    points += noise_rng.normal(0.0, noise_mm / math.sqrt(3.0), size=points.shape)

    for _ in range(n_gaps):
        marker = len(RIGID_LABELS) + int(gap_rng.integers(len(SOFT_LABELS)))
        start = int(gap_rng.integers(hand.release_frame, len(points) - 8))
        points[start : start + int(gap_rng.integers(3, 9)), marker] = np.nan
    return Trial(labels=LABELS, points=points, rate=float(rate), first_frame=1)


def sample_trial(k: int) -> Trial:
    """Trial k (1-based) of the project's sample data.

    ``simulate_trial(k)`` with the default rig; trial 3 also has four short gaps, so that the
    tools' handling of missing markers is exercised.
    """
    return simulate_trial(k, n_gaps=4 if k == 3 else 0)


def write_sample_data(folder: str | Path, *, n_trials: int = 5) -> list[Path]:
    """Write the project's sample data: trial 5 as a Vicon Nexus CSV, the others as C3D.

    Parameters
    ----------
    folder : where to write (made if missing); existing files of the same names are replaced.
    n_trials : number of trials; trial k is ``sample_trial(k)``.

    Returns
    -------
    list of Path
        The files written, in trial order: ``pendulum_trial1.c3d`` ... ``pendulum_trial4.c3d``,
        ``pendulum_trial5.csv`` (subject ``Pendulum``).

    Raises
    ------
    OutputError
        ``folder`` is a file or cannot be made, or a file cannot be written.

    Notes
    -----
    The five trials hold 25 cycles, as in the paper's experiment. Analysed with the first frame as
    the reference and the axis from marker 1 to marker 2, the largest ||E|| of a TCPE is about
    1.4, of the homogeneous fit about 0.5, the largest ||dphi|| about 100 degrees, and the RMSE
    of the angle about the axis orders as in the paper's Table 1 for the TCPE groups: combined
    and E best, then dphi, all of them below the rigid-body and homogeneous-deformation fits and
    below the group of all TCPEs.
    """
    from .io import write_c3d, write_vicon_csv

    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{folder}: expected a folder for the sample trials, found a file")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{folder}: cannot make the folder: {exc.strerror or exc}") from exc
    paths = []
    for k in range(1, n_trials + 1):
        trial = sample_trial(k)
        if k == 5:
            path = folder / f"pendulum_trial{k}.csv"
            write_vicon_csv(trial, path, subject="Pendulum")
        else:
            path = folder / f"pendulum_trial{k}.c3d"
            write_c3d(trial, path)
        paths.append(path)
    return paths
