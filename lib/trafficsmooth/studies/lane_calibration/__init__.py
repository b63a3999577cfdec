"""Calibrating the cut-in / cut-out model of :mod:`trafficsmooth.sim.lanes` on the I-24 radar data.

The paper's coefficients came from unpublished data; this module estimates ours from the instrumented
vehicle's radar (columns SpaceGap, RelativeVelocity, TrackID, LateralDistance, ValidPt of each drive).

Detector. With gap ``g`` (m) and relative velocity ``rv = v_lead - v_ego`` (m/s) on the 0.1 s grid, the
gap a steady leader explains is ``g[k] + (rv[k] + rv[k+1]) dt / 2``; the *residual* of step k is the rest::

    res[k] = g[k+1] - g[k] - (rv[k] + rv[k+1]) dt / 2        (m)

A held radar value (``g[k+1] == g[k]`` exactly, the radar repeating itself) gets no residual of its own: the
step that ends the hold carries the whole unexplained change since the hold began. Steps with
``|res| > res_tol`` are *anomalous*; runs of them separated by at most ``merge_steps`` ordinary steps form a
*transition* (the preprocessing interpolated most leader changes over 1 to 30 rows, with fractional
TrackIDs). For a transition from row ``s`` (last row before) to row ``e`` (first row after), the *jump* is
the gap change that neither leader's relative velocity explains, with ``rv_pre`` / ``rv_post`` the median rv
over the ``pre_steps`` rows before / ``persist_steps`` rows after (robust to the spurious rv values that
often accompany a change of target)::

    J = g[e] - g[s] - (rv_pre + rv_post) / 2 * (e - s) dt        (m)

It is a cut-in when ``J <= -jump_min`` and a cut-out when ``J >= jump_min`` (default 5 m: a lane change
adds or removes at least one vehicle length), provided that

* every row from ``pre_steps`` before to ``persist_steps`` after is valid (ValidPt true, gap and rv present,
  ``0 < g < max_gap`` -- 252 m is the radar's "no target" -- and not inside a hold longer than
  ``max_hold_steps``),
* the ``pre_steps`` before and the ``persist_steps`` after hold no anomalous step (the old leader was followed
  steadily, and the new gap persists and evolves as the new rv says),
* the radar's track changed: the most frequent integer TrackID of the ``pre_steps`` rows before differs from
  that of the ``persist_steps`` rows after (fractional TrackIDs are the publisher's interpolation and are
  ignored; a window without any integer TrackID holds no radar record and rejects the candidate), unless
  ``require_track_change`` is False,
* the transition lasts at most ``max_transition_steps``, and
* it is not undone by the next (or previous) transition within ``dropout_steps`` (jumps of opposite signs
  summing to less than ``jump_min``): that is a radar dropout or a spurious target, not a lane change.

Exposure is every step whose window of rows ``[k - pre_steps, k + 1 + persist_steps]`` is valid, whose
``pre_steps`` before hold no anomalous step, and which is not inside a transition (its first step counts):
the steps at which a lane change would have been seen. Each event and exposure step is binned by the gap
(m) and leader speed ``v_ego + rv`` (m/s) of its row (for events: the last row before, with ``rv_pre``).
Rates are per 0.1 s step, per ego vehicle, as in the simulator.

Fits. ``P_in(h, v_lead)``: piecewise in ``v_lead`` with one breakpoint chosen among candidates by the
largest held-out likelihood (folds of drives; or the largest in-sample likelihood), each piece a quadratic
in ``h``; ``P_out(v_lead)``: a quadratic. Both by maximum
likelihood of the per-step events (Poisson approximation of the Bernoulli steps, rates clipped at 0). Gap
ratio at cut-in (new gap / old gap): a normal clipped to [0, 1], fitted by censored maximum likelihood.
"""

from .calibration import (  # noqa: F401
    Calibration,
    bootstrap_coefficients,
    calibrate,
    detect_drives,
    directions,
)
from .detector import (  # noqa: F401
    _INT_COLUMNS,
    _TEXT_COLUMNS,
    EVENT_COLUMNS,
    Detection,
    _empty_candidates,
    _empty_detection,
    _nanmedian,
    _runs,
    _track_mode,
    _window_all,
    detect_lane_changes,
    residuals,
    valid_rows,
)
from .fits import (  # noqa: F401
    ClippedNormalFit,
    PiecewiseFit,
    PolyFit,
    _exposure_histogram,
    breakpoint_cv,
    fit_clipped_normal,
    fit_piecewise_cut_in,
    fit_poly_rate,
    placement_ratio,
    poly_loglik,
)
from .radar import (  # noqa: F401
    CV_FOLDS,
    DEFAULT_BREAKPOINTS,
    DEFAULT_DETECTOR,
    DEFAULT_H_EDGES,
    DEFAULT_V_EDGES,
    KMH_TO_MS,
    LIKELIHOOD_FLOOR,
    MIN_PIECE_EVENTS,
    NO_TARGET_GAP,
    RADAR_COLUMNS,
    Z95,
    DetectorConfig,
    RadarSeries,
    read_radar,
)
from .rates import (  # noqa: F401
    bin_rates,
    poisson_interval,
    wilson_interval,
)
