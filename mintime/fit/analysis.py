"""What a fit says, channel by channel: the errors against the noise, the offsets, the
stretches where the model fails and the residuals over the operating envelope."""

from __future__ import annotations

import numpy as np

from mintime.fit.observations import BY_CHANNEL, OFFSET_BOUND, OFFSET_OF
from mintime.fit.options import Options
from mintime.fit.problem import _runs
from mintime.fit.result import Correlation
from ocp.estimation_result import FitResult
from vehicle.context import G


def channel_metrics(fit: FitResult) -> dict[str, dict]:
    """Per-channel figures of a fit over all its segments (as ``Correlation.channels``)."""
    parts: dict[str, list] = {}
    for sf in fit.segments:
        for name, r in sf.residual.items():
            parts.setdefault(name.removeprefix("meas_"), []).append(
                (sf.model[name], sf.data[name], r, sf.sigma[name]))
    out = {}
    for ch, ps in parts.items():
        m, d, r = (np.concatenate([p[i] for p in ps]) for i in range(3))
        out[ch] = _metrics(m, d, r, float(np.mean([p[3] for p in ps])))
    return out


def _metrics(model: np.ndarray, data: np.ndarray, resid: np.ndarray, sigma: float) -> dict:
    ok = np.isfinite(resid)
    err = (model - data)[ok]
    rms = float(np.sqrt(np.mean(err**2))) if ok.any() else float("nan")
    rng = float(np.ptp(data[ok])) if ok.any() else float("nan")
    return {"rms": rms, "nrmse": rms / rng if rng > 0 else float("nan"),
            "rms_over_sigma": float(np.sqrt(np.mean(resid[ok] ** 2))) if ok.any() else
            float("nan"), "sigma": sigma, "chi2": float(np.sum(resid[ok] ** 2)),
            "n": int(ok.sum()), "bias_over_sigma": float(np.mean(resid[ok])) if ok.any() else
            float("nan")}


def analyse(corr: Correlation) -> None:
    """Fill the figures, stretches, envelope bins and findings of ``corr``."""
    all_r: dict[str, list] = {}
    for log, sf in zip(corr.logs, corr.fit.segments):
        per = {}
        for name, r in sf.residual.items():
            ch = name.removeprefix("meas_")
            per[ch] = _metrics(sf.model[name], sf.data[name], r, sf.sigma[name])
            all_r.setdefault(ch, []).append((sf.model[name], sf.data[name], r, sf.sigma[name]))
        offsets = {k.split(":", 1)[1]: _offset_entry(corr, k, v)
                   for k, v in corr.fit.estimates.items() if k.startswith(sf.name + ":")}
        corr.per_log[sf.name] = {"channels": per, "offsets": offsets, **corr.mesh[sf.name]}
        corr.stretches += failing_stretches(log, sf, corr.options)
    for ch, parts in all_r.items():
        m, d, r = (np.concatenate([p[i] for p in parts]) for i in range(3))
        corr.channels[ch] = _metrics(m, d, r, float(np.mean([p[3] for p in parts])))
    corr.envelope = envelope(corr)
    corr.findings = offsets_at_bound(corr) + findings(corr)


def _offset_entry(corr: Correlation, key: str, value: float) -> dict:
    """A fitted sensor offset: value, standard error, prior, bound and whether it is on it."""
    o = OFFSET_OF.get(key.split(":", 1)[1])
    out = {"value": value, "stderr": corr.fit.stderr(key)}
    if o is not None:
        prior = corr.options.prior(o.channel)
        bound = OFFSET_BOUND * prior
        out.update(prior_sigma=prior, bound=bound, at_bound=bool(abs(value) > bound * 0.999))
    return out


def offsets_at_bound(corr: Correlation) -> list[str]:
    """Findings for the sensor offsets that ended on their bounds."""
    lines = []
    for name, info in corr.per_log.items():
        for key, o in info["offsets"].items():
            if o.get("at_bound"):
                ch = OFFSET_OF[key].channel
                lines.append(f"{ch} of {name}: its sensor offset is on its bound "
                             f"({o['value']:+.3g} {BY_CHANNEL[ch].unit}, {OFFSET_BOUND:g} x its "
                             f"prior sigma {o['prior_sigma']:.3g}): the log differs from the model "
                             "by more than a sensor offset can; check the channel's sign, unit "
                             "and mounting, or the model (--offset-prior widens the prior)")
    return lines


def operating(log, sf) -> dict[str, np.ndarray]:
    """Measured speed, a_y, a_x and distance at the fit's measurement times."""
    t = sf.t
    ch = log.channels
    speed = np.interp(t, log.t, ch["speed"])
    if "ay" in ch:
        ay = np.interp(t, log.t, ch["ay"])
    else:
        ay = speed * np.interp(t, log.t, ch["yaw_rate"])
    ax = np.interp(t, log.t, ch["ax"]) if "ax" in ch else np.gradient(speed, t)
    dist = np.concatenate([[0.0], np.cumsum(np.diff(log.t) * 0.5 * (ch["speed"][1:] +
                                                                   ch["speed"][:-1]))])
    return {"speed": speed, "ay": ay, "ax": ax, "distance": np.interp(t, log.t, dist)}


def failing_stretches(log, sf, options: Options) -> list[dict]:
    """Where the normalised residual of a channel stays beyond ``options.threshold`` for at
    least ``options.min_duration``: merged over channels, with the operating point."""
    op = operating(log, sf)
    spans = []
    for name, r in sf.residual.items():
        bad = np.nan_to_num(np.abs(r)) > options.threshold
        for i, j in _runs(bad):
            if sf.t[j] - sf.t[i] + (sf.t[1] - sf.t[0]) >= options.min_duration:
                spans.append([i, j, {name.removeprefix("meas_")}])
    spans.sort()
    merged = []
    for i, j, chans in spans:
        if merged and i <= merged[-1][1] + 1:
            merged[-1][1] = max(merged[-1][1], j)
            merged[-1][2] |= chans
        else:
            merged.append([i, j, set(chans)])
    out = []
    for i, j, chans in merged:
        sl = slice(i, j + 1)
        worst = {c: float(np.nanmax(np.abs(sf.residual[f"meas_{c}"][sl]))) for c in chans}
        out.append({"log": sf.name, "t_start": float(sf.t[i]), "t_end": float(sf.t[j]),
                    "s_start": float(op["distance"][i]), "s_end": float(op["distance"][j]),
                    "speed_mean": float(np.mean(op["speed"][sl])),
                    "ay_mean": float(np.mean(op["ay"][sl])),
                    "abs_ay_mean": float(np.mean(np.abs(op["ay"][sl]))),
                    "ax_mean": float(np.mean(op["ax"][sl])),
                    "channels": sorted(chans), "max_abs_residual": worst})
    return out


SPEED_BIN, ACC_BIN = 5.0, 0.25 * G   # m/s, m/s^2


def envelope(corr: Correlation) -> dict:
    """Residuals binned over the operating envelope: per channel and per bin of speed, |a_y| and
    a_x, the count, the mean and the RMS of the normalised residual (lateral channels signed
    with the turn, so positive means the model overpredicts the magnitude)."""
    rows = {"speed": [], "abs_ay": [], "ax": []}
    res: dict[str, list] = {}
    channels = [n.removeprefix("meas_") for n in dict.fromkeys(
        n for sf in corr.fit.segments for n in sf.residual)]
    for log, sf in zip(corr.logs, corr.fit.segments):
        op = operating(log, sf)
        rows["speed"].append(op["speed"])
        rows["abs_ay"].append(np.abs(op["ay"]))
        rows["ax"].append(op["ax"])
        turn = np.sign(op["ay"])
        for ch in channels:     # a channel this log lacks (absent, excluded): NaN, not fitted
            r = sf.residual.get(f"meas_{ch}", np.full(len(sf.t), np.nan))
            res.setdefault(ch, []).append(r * turn if BY_CHANNEL[ch].lateral else r)
    op = {k: np.concatenate(v) for k, v in rows.items()}
    out = {}
    for axis, width in (("speed", SPEED_BIN), ("abs_ay", ACC_BIN), ("ax", ACC_BIN)):
        edges = np.arange(np.floor(op[axis].min() / width), np.ceil(op[axis].max() / width) + 1)
        edges = edges * width if len(edges) > 1 else np.array([0.0, width])
        which = np.clip(np.digitize(op[axis], edges) - 1, 0, len(edges) - 2)
        table = {}
        for ch, parts in res.items():
            r = np.concatenate(parts)
            cells = []
            for b in range(len(edges) - 1):
                sel = (which == b) & np.isfinite(r)
                cells.append({"lo": float(edges[b]), "hi": float(edges[b + 1]),
                              "n": int(sel.sum()),
                              "mean": float(np.mean(r[sel])) if sel.any() else None,
                              "rms": float(np.sqrt(np.mean(r[sel] ** 2))) if sel.any() else None})
            table[ch] = cells
        out[axis] = table
    return out


def findings(corr: Correlation, min_count: int = 20, level: float = 2.0) -> list[str]:
    """Sentences saying where in the envelope the model does not hold, worst first.

    A bin fails for a channel when its mean normalised residual exceeds ``level`` in magnitude
    (a bias of two noise standard deviations, sustained over at least ``min_count`` samples);
    neighbouring failing bins of the same sign make one sentence, which also says how many of
    the channel's other populated bins hold.
    """
    lines = []
    unit = {"speed": ("m/s", 1.0), "abs_ay": ("g", G), "ax": ("g", G)}
    label = {"speed": "speed", "abs_ay": "|a_y|", "ax": "a_x"}
    for axis, table in corr.envelope.items():
        u, f = unit[axis]
        for ch, cells in table.items():
            full = [c for c in cells if c["n"] >= min_count]
            bad = [abs(c["mean"]) > level for c in full]
            groups, run = [], []
            for c, is_bad in zip(full, bad):
                if is_bad and (not run or (np.sign(c["mean"]) == np.sign(run[-1]["mean"]) and
                                           np.isclose(c["lo"], run[-1]["hi"]))):
                    run.append(c)
                    continue
                if run:
                    groups.append(run)
                run = [c] if is_bad else []
            if run:
                groups.append(run)
            n_ok = len(full) - sum(bad)
            for g in groups:
                worst = max((c["mean"] for c in g), key=abs)
                word = "overpredicts" if worst > 0 else "underpredicts"
                lines.append((abs(worst), f"{ch}: the model {word} it at {label[axis]} "
                                          f"{g[0]['lo'] / f:.2f}-{g[-1]['hi'] / f:.2f} {u} "
                                          f"(mean residual {worst:+.1f} sigma; {n_ok} of "
                                          f"{len(full)} bins hold)"))
    return [text for _, text in sorted(lines, key=lambda x: -x[0])]
