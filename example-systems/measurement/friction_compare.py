"""Comparing a simulated friction curve with measured friction (physics.md §12, the thesis'
§4.2): the measured revolutions aligned by shaft angle and drawn as a per-angle histogram
normalised to [0, 1]; the simulated curve fitted to the measurement's per-angle median by an
angle shift, a vertical offset and a first-order sensor lag, with the residual reported.

    from friction_compare import histogram, fit
    angles, levels, h = histogram(t, f_measured, omega, phi0)
    result = fit(t, f_measured, omega, phi0, sim_angle, sim_friction)
"""

import numpy as np


def shaft_angle(t, omega, phi0=0.0):
    """The shaft angle (rad, in [0, 2 pi)) of each measured time at constant speed."""
    return np.mod(phi0 + omega * np.asarray(t, float), 2 * np.pi)


def detrend(t, f, omega):
    """The measurement without a linear drift (a sensor's zero creeping), taken zero at the
    record's start: the slope of the revolutions' means over time, removed from every sample."""
    t, f = np.asarray(t, float), np.asarray(f, float)
    revolution = np.floor(omega * (t - t[0]) / (2 * np.pi)).astype(int)
    full = [r for r in np.unique(revolution) if np.sum(revolution == r) > 1]
    if len(full) < 2:
        return f.copy()
    times = np.array([t[revolution == r].mean() for r in full])
    means = np.array([f[revolution == r].mean() for r in full])
    slope = np.polyfit(times, means, 1)[0]
    return f - slope * (t - t[0])


def histogram(t, f, omega, phi0=0.0, n_angle=180, n_level=80):
    """Per-angle histogram of the measured friction over all revolutions, each angle's column
    normalised to [0, 1]: (angle centres in degrees, level centres, h[n_level, n_angle])."""
    phi = np.degrees(shaft_angle(t, omega, phi0))
    f = np.asarray(f, float)
    edges_a = np.linspace(0.0, 360.0, n_angle + 1)
    edges_l = np.linspace(f.min(), f.max(), n_level + 1)
    h, _, _ = np.histogram2d(f, phi, bins=[edges_l, edges_a])
    peak = h.max(axis=0, keepdims=True)
    h = np.divide(h, peak, out=np.zeros_like(h), where=peak > 0)
    return 0.5 * (edges_a[1:] + edges_a[:-1]), 0.5 * (edges_l[1:] + edges_l[:-1]), h


def per_angle_median(t, f, omega, phi0=0.0, n_angle=360):
    """The measurement's median in each of `n_angle` bins of shaft angle, put at each bin's
    mean angle and interpolated onto the bins' centres (so that where in a bin the samples fall
    does not shift the curve): (degrees, median)."""
    phi = np.degrees(shaft_angle(t, omega, phi0))
    f = np.asarray(f, float)
    bins = np.minimum((phi / 360.0 * n_angle).astype(int), n_angle - 1)
    centres = (np.arange(n_angle) + 0.5) * 360.0 / n_angle
    at, med = [], []
    for k in range(n_angle):
        sel = bins == k
        if np.any(sel):
            at.append(phi[sel].mean())
            med.append(np.median(f[sel]))
    if not at:
        return centres, np.full(n_angle, np.nan)
    return centres, np.interp(centres, np.array(at), np.array(med), period=360.0)


def lagged(curve, omega, tau, n_angle):
    """A periodic curve sampled at `n_angle` equal angles after a first-order lag of time
    constant `tau` (s) at shaft speed `omega`: exact in Fourier space."""
    if tau <= 0.0:
        return curve
    spectrum = np.fft.rfft(curve)
    k = np.arange(spectrum.size)
    return np.fft.irfft(spectrum / (1.0 + 1j * k * omega * tau), n=n_angle)


def _correlation(m_spec, s_spec, n, shift):
    """`mean(m(phi) s(phi - shift))` of two zero-mean periodic curves from their spectra, for a
    shift in samples (any real number: the Fourier shift is exact for periodic curves)."""
    k = np.arange(m_spec.size)
    w = np.full(m_spec.size, 2.0)
    w[0] = 1.0
    if n % 2 == 0:
        w[-1] = 1.0
    return float(np.sum(w * np.real(m_spec * np.conj(s_spec) * np.exp(2j * np.pi * k * shift / n)))) / n**2


def _best_shift(m_spec, s_spec, n):
    """The shift (samples, fractional) of largest correlation, and that correlation."""
    corr = np.fft.irfft(m_spec * np.conj(s_spec), n=n) / n
    j = int(np.argmax(corr))
    a, b, c = corr[(j - 1) % n], corr[j], corr[(j + 1) % n]
    frac = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) < 0 else 0.0
    shift = j + frac
    return shift, _correlation(m_spec, s_spec, n, shift)


def fit(t, f, omega, phi0, sim_deg, sim_f, taus=None, n_angle=360):
    """The shift (degrees), offset and sensor lag (s) that bring the simulated curve
    `(sim_deg, sim_f)` nearest the measurement's per-angle median after its drift is removed:
    `measured(phi) ~ lag(sim)(phi - shift) + offset`, least squares. Each lag of `taus`
    (default: 0 to a twentieth of a revolution) gets its best shift by cross-correlation
    (to a fraction of the angle grid); the offset is the mean difference; the best lag is
    refined by a parabola through its neighbours."""
    period = 2 * np.pi / omega
    taus = np.linspace(0.0, 0.05 * period, 121) if taus is None else np.asarray(taus, float)
    centres, med = per_angle_median(t, detrend(t, f, omega), omega, phi0, n_angle)
    ok = np.isfinite(med)
    if not np.all(ok):
        med = np.interp(centres, centres[ok], med[ok], period=360.0)
    sim = np.interp(centres, np.asarray(sim_deg, float), np.asarray(sim_f, float), period=360.0)
    m0 = med - med.mean()
    m_spec = np.fft.rfft(m0)

    def cost(tau):
        s = lagged(sim, omega, tau, n_angle)
        s0 = s - s.mean()
        shift, c = _best_shift(m_spec, np.fft.rfft(s0), n_angle)
        return np.mean(m0**2) + np.mean(s0**2) - 2.0 * c, shift

    costs = np.array([cost(tau)[0] for tau in taus])
    j = int(np.argmin(costs))
    tau = taus[j]
    if 0 < j < len(taus) - 1:
        a, b, c = costs[j - 1], costs[j], costs[j + 1]
        if a - 2 * b + c > 0:
            tau = taus[j] + 0.5 * (a - c) / (a - 2 * b + c) * (taus[1] - taus[0])
    residual2, shift = cost(tau)
    s = lagged(sim, omega, tau, n_angle)
    spectrum = np.fft.rfft(s)
    k = np.arange(spectrum.size)
    model = np.fft.irfft(spectrum * np.exp(-2j * np.pi * k * shift / n_angle), n=n_angle)
    offset = float(med.mean() - model.mean())
    shift_deg = shift * 360.0 / n_angle
    if shift_deg > 180.0:
        shift_deg -= 360.0
    return dict(shift_deg=float(shift_deg), offset=offset, lag_s=float(tau),
                rms=float(np.sqrt(max(residual2, 0.0))), angles=centres, median=med,
                fitted=model + offset)
