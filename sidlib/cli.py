"""The ``sidlib`` command line (``python -m sidlib`` does the same).

Exit status: 0 on success, 2 on bad input with a one-line reason on stderr;
1 when a book chapter or every run of a campaign failed, 130 when a campaign
is interrupted (its runs so far are kept: the same command resumes).
A user error never ends in a traceback; only sidlib's own errors (and the
operating system's file errors) are caught, so real bugs still show one.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import sys
import warnings

from .exceptions import SidlibError

__all__ = ["main", "build_parser"]

EXIT_OK = 0
EXIT_USAGE = 2


class _UserError(Exception):
    """A command-line misuse found after argument parsing."""


def _warn_line(message, category, filename, lineno, file=None, line=None):
    text = str(message).splitlines()[0] if str(message) else category.__name__
    if issubclass(category, RuntimeWarning) and "encountered in" in text:
        # numpy's floating-point warnings: say where and what it means, once
        where = pathlib.Path(str(filename)).stem
        text = (f"numerical trouble in {where} ({text}): the record's magnitudes or units "
                "are probably absurd; do not trust the numbers")
    if text in _SEEN:
        return
    _SEEN.add(text)
    print(f"sidlib: warning: {text}", file=sys.stderr)


_SEEN = set()


def _out_path(arg, *records, files=(), overwrite=False, figure=False):
    """Resolve an output path: never an input file, never an existing file unless asked.

    Parameters
    ----------
    arg : str
        The output path the user gave.
    *records : str
        Maneuver records read: ``X.csv`` and its sidecar ``X.json`` are inputs.
    files : iterable of str or None
        Every other file read, as given (a model file, a compat or estimate
        JSON, a sweep file); None entries are skipped.
    overwrite : bool
        Let an existing file that is no input be replaced.
    figure : bool
        The path is a figure: its suffix must name a format matplotlib
        writes (checked before anything is written; a name without one
        would be saved under another name, ``x`` as ``x.png``).
    """
    out = pathlib.Path(arg)
    if out.is_dir():
        raise _UserError(f"{out}: is a folder, not a file name")
    if out.exists():
        read = [q for p in records for q in (pathlib.Path(p), pathlib.Path(p).with_suffix(".json"),
                                              pathlib.Path(p).with_suffix(".csv"))]
        read += [pathlib.Path(p) for p in files if p is not None]
        for q in read:
            if q.is_file() and os.path.samefile(out, q):   # also through links
                raise _UserError(f"{out}: refusing to overwrite an input file")
        if not overwrite:
            raise _UserError(f"{out}: exists (--overwrite replaces it)")
    if figure:
        _figure_format(out)
    return out


def _figure_format(path):
    """The format of a figure file, from its suffix; a :class:`_UserError` if none is written."""
    from matplotlib.backend_bases import FigureCanvasBase  # matplotlib: only for a --plot

    kinds = FigureCanvasBase.get_supported_filetypes()
    kind = path.suffix[1:].lower()
    if kind not in kinds:
        what = f"suffix {path.suffix!r}" if path.suffix else "no suffix"
        raise _UserError(f"{path}: {what} is not a figure format; end the name in one of "
                         + ", ".join(f".{k}" for k in sorted(kinds)))
    return kind


def _model_file(spec):
    """The file a ``--model`` spec reads (None for a rig model's name)."""
    from .modelfile import model_source_path

    return model_source_path(spec)


def _write_json(obj, path):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=2) + "\n")


# -- subcommands -------------------------------------------------------------

def _cmd_check(args):
    from .io import find_saturation, read_maneuver

    m = read_maneuver(args.maneuver)
    speed = "" if m.airspeed_mps is None else f", airspeed {m.airspeed_mps:g} m/s"
    what = ("generic record" if m.is_generic else f"axis {m.axis}")
    print(f"{m.path}: ok — {what}, {len(m.data)} samples at "
          f"{m.sample_rate_hz:g} Hz, T = {m.duration_s:.2f} s{speed}")
    units = m.units

    def named(cols):
        return ", ".join(f"{c} [{units.get(c, '?')}]" for c in cols)

    if m.is_generic:
        print(f"generic record: inputs [{named(m.inputs)}], outputs [{named(m.outputs)}]")
        kept = {c: u for c, u in m.data_units.items() if u == units.get(c) and c != "t"
                and u not in ("s", "rad", "rad/s", "rad/s^2")}
        if kept:
            print("kept as given (not converted): " + ", ".join(f"{c} [{u}]"
                                                                for c, u in kept.items()))
        others = [c for c in m.data.columns if c not in m.inputs + m.outputs]
        if others:
            print("other columns: " + named(others))
    else:
        print("columns: " + named(m.data.columns))
    if m.description:
        print(f"description: {m.description.splitlines()[0] if m.description else ''}")
    sat = find_saturation(m)                 # the reader has warned of each on stderr
    for clipped, what in ((False, "saturated gyro samples"),
                          (True, "gyro samples flat at their extreme (clipped?)")):
        cols = [f"{c} {f.count}" for c, f in sat.items() if (f.range_rad_s is None) == clipped]
        if cols:
            print(f"{what}: " + ", ".join(cols)
                  + ("; give gyro_range_dps in the sidecar to check against the gyro's range"
                     if clipped else ""))
    from .io import check_band
    if args.band is not None:
        check_band(m, args.band)
        print(f"band {args.band[0]:g}–{args.band[1]:g} Hz: ok (2/T = {2 / m.duration_s:.3f} Hz)")
        return EXIT_OK
    from .transforms import default_band
    try:                                   # what sidlib estimate's fdoe and fdee would use
        band = default_band(m.duration_s)
        check_band(m, band, default=True)
    except SidlibError as exc:
        warnings.warn(f"default band: {exc}; the frequency-domain methods (fdoe, fdee) "
                      "refuse this record", UserWarning, stacklevel=1)
        print("default band: none (see the warning)")
    else:
        print(f"default band {band[0]:g}–{band[1]:g} Hz: ok (2/T rounded up to 0.02 Hz)")
    return EXIT_OK


def _cmd_simulate(args):
    from . import rig

    out = pathlib.Path(args.out)
    if args.campaign:
        paths = rig.simulate_campaign(args.campaign, out, seed=args.seed,
                                      overwrite=args.overwrite)
        print(f"wrote {len(paths)} files to {out}")
        return EXIT_OK
    if not (args.axis and args.shape):
        raise _UserError("give --campaign NAME, or --axis and --shape")
    if args.name is not None:
        _file_stem(args.name)
    from .io import write_maneuver
    m = rig.simulate_maneuver(args.axis, args.shape, pulse_width_s=args.pulse_width,
                              amplitude_deg=args.amplitude, duration_s=args.duration,
                              seed=args.seed,
                              turbulence_intensity=args.turbulence)
    name = args.name or f"{args.axis}_{str(args.shape).replace('-', '')}_seed{args.seed}"
    csv, js = write_maneuver(m, out / f"{name}.csv", overwrite=args.overwrite,
                             float_format="%.6f")
    print(f"wrote {csv} and {js}")
    return EXIT_OK


def _file_stem(name):
    """``--name``: a file stem written inside ``--out``, never a path out of it."""
    if name in ("", ".", "..") or "/" in name or "\\" in name:
        raise _UserError(f"--name {name!r}: give a file stem (no folder, no '/', not '..'); "
                         "--out names the folder")
    if name.lower().endswith((".csv", ".json")):
        raise _UserError(f"--name {name!r}: give the file stem without its suffix "
                         f"(it writes {pathlib.Path(name).stem}.csv and .json)")
    return name


def _cmd_compat(args):
    out = _out_path(args.json, args.maneuver, overwrite=args.overwrite) if args.json else None
    from .compat import estimate_compatibility
    from .io import read_maneuver

    m = read_maneuver(args.maneuver)
    res = estimate_compatibility(m, kinematics=args.kinematics, smooth_gyros=args.smooth,
                                 gyros=args.gyros)
    with _pandas_display():
        print(res.summary().to_string(float_format=lambda v: f"{v:.6g}"))
    print(f"converged: {res.converged}  iterations: {res.iterations}  cost: {res.cost:.6g}")
    if out:
        _write_json(res.to_dict(), out)
        print(f"wrote {out}")
    return EXIT_OK


#: What tdoe's corrected standard errors are, by ``result.info["corrected_bounds"]``.
_CORRECTIONS = {
    "larger": "the larger of the process-noise and the autoregressive bound",
    "process-noise": "the residuals as the model's response to a gust",
    "autoregressive": "the residuals as a vector autoregression",
    "morelli-klein": "Morelli & Klein's lag-window sum",
}


def _read_for_airspeed(path, model, airspeed):
    """The record, with ``--airspeed`` checked against the model and the sidecar.

    ``--airspeed`` gives the airspeed of a model that uses one (pitch, yaw)
    when the record's sidecar does not; it is an error on a model that uses
    none and when it differs from the sidecar's ``airspeed_mps``.
    """
    from .io import read_maneuver
    from .modelfile import uses_airspeed

    if airspeed is not None and not uses_airspeed(model):
        raise _UserError(f"--airspeed {airspeed:g}: model {model} uses no airspeed; "
                         "leave --airspeed out")
    try:
        m = read_maneuver(path)
    except SidlibError as exc:
        if airspeed is not None and getattr(exc, "column", None) == "airspeed_mps" and \
                "missing" in getattr(exc, "message", ""):
            raise _UserError(f"{exc}; a rig-axis sidecar must state the run's airspeed "
                             "itself (--airspeed does not stand in for it): add "
                             f'"airspeed_mps": {airspeed:g} to it') from None
        raise
    given = m.airspeed_mps
    if (airspeed is not None and given is not None and math.isfinite(airspeed) and airspeed > 0
            and not math.isclose(airspeed, given, rel_tol=1e-9)):   # (a bad one: the model says)
        raise _UserError(f"--airspeed {airspeed:g} m/s contradicts {m.path}'s sidecar "
                         f"(airspeed_mps {given:g} m/s): correct the sidecar, or leave "
                         "--airspeed out")
    return m


def _cmd_estimate(args):
    out = (_out_path(args.json, args.maneuver, files=(args.compat, _model_file(args.model),
                                                      _servo_file(args.servo)),
                     overwrite=args.overwrite) if args.json else None)
    from .estimation import estimate

    m = _read_for_airspeed(args.maneuver, args.model, args.airspeed)
    if args.boundary and args.method != "fdoe":
        raise _UserError(f"--boundary is an option of fdoe, not of {args.method} "
                         "(tdoe and fem simulate from the record's start and need none)")
    extra = {"boundary": True} if args.boundary else {}
    if args.bias:
        if args.method not in ("tdoe", "fem"):
            raise _UserError(f"--bias is an option of tdoe and fem, not of {args.method} (the "
                             "frequency-domain methods leave out 0 Hz, where a bias is)")
        extra["bias"] = list(args.bias)
    if args.hold:
        if args.method != "fem":
            raise _UserError(f"--hold is an option of fem, not of {args.method} (tdoe "
                             "interpolates the input linearly)")
        extra["hold"] = args.hold
    if args.estimate_x0:
        if args.method != "tdoe":
            raise _UserError(f"--estimate-x0 is an option of tdoe, not of {args.method} "
                             "(fdoe: --boundary)")
        extra["estimate_x0"] = list(args.estimate_x0)
    res = estimate(m, args.model, method=args.method, band_hz=args.band, df_hz=args.df,
                   compat=args.compat, servo=args.servo, airspeed_mps=args.airspeed,
                   detrend=not args.no_detrend, **extra)
    print(res.summary_text(lambda v: f"{v:.4f}"))     # from the arrays: no pandas
    flagged = res.correlated(0.9)
    if len(flagged):
        print("highly correlated (|r| > 0.9): "
              + ", ".join(f"{a}–{b} {r:+.2f}" for a, b, r in flagged))
    print(f"method: {res.method}  band: {res.band_hz[0]:.3f}–{res.band_hz[1]:.3f} Hz  "
          f"converged: {res.converged}  iterations: {res.iterations}  cost: {res.cost:.6g}")
    if res.info.get("corrected_bounds"):
        trim = (f", plus the error of the trim's mean ({res.info['trim_samples']} samples)"
                if res.info.get("trim_samples") else "")
        print(f"std_error_corrected: {_CORRECTIONS.get(res.info['corrected_bounds'], '')}"
              f" ({res.info['corrected_bounds']}){trim}")
    for key in ("coloured_residuals", "trim", "grid", "no_process_noise", "intersample"):
        if res.info.get(key):
            print(f"note: {res.info[key]}")
    if res.info.get("corrected_bounds_withheld"):
        print(f"std_error_corrected: {res.info['corrected_bounds_withheld']}")
    if res.info.get("start"):
        print(f"started from: {res.info['start']}")
    if out:
        _write_json(res.to_dict(), out)
        print(f"wrote {out}")
    return EXIT_OK


def _servo_file(spec):
    """The servo JSON a ``--servo`` spec reads (None for ``paper`` and ``none``)."""
    return None if spec in (None, "paper", "none") else spec


def _servo_spec(text):
    """``--servo``: ``paper``, ``none`` or a servo JSON file (what 'sidlib servo --json' writes)."""
    if text in ("paper", "none") or text.lower().endswith(".json"):
        return text
    raise argparse.ArgumentTypeError(f"{text!r} is not paper, none or a SERVO.json file "
                                     "(what 'sidlib servo --json' writes)")


def _bench_record(path):
    """A bench record: sidecar axis ``bench``, or a generic record (any surface name)."""
    from .io import read_maneuver

    m = read_maneuver(path)
    if not (m.axis == "bench" or m.is_generic):
        raise _UserError(f"{m.path}: a {m.axis} record, not a bench record (sidecar "
                         "\"axis\": \"bench\", or a generic record's inputs/outputs naming "
                         "<surface>_cmd and <surface>)")
    return m


def _bench_surface(runs, surface, *, angles=False):
    """The surface benched in every run (``--surface`` or the one pair the records have).

    Each run must have ``<surface>_cmd`` and ``<surface>`` in the same unit
    (rad once read, for angles; ``angles``: required, for a rate in deg/s).
    """
    from .bench import bench_surfaces

    if surface is None:
        found = bench_surfaces(runs[0])
        if not found:
            raise _UserError(f"{runs[0].path}: no command and measured deflection columns "
                             "(<surface>_cmd with <surface>, e.g. eta_cmd and eta)")
        if len(found) > 1:
            raise _UserError(f"{runs[0].path}: benches {', '.join(found)}: choose one with "
                             "--surface")
        surface = found[0]
    for m in runs:
        have = bench_surfaces(m)
        for c in (f"{surface}_cmd", surface):
            if c not in m.columns:
                raise _UserError(f"{m.path}: column {c}: missing (--surface {surface} needs "
                                 f"{surface}_cmd and {surface}; the record benches "
                                 f"{', '.join(have) or 'no surface'})")
        u_cmd, u_out = m.data_units.get(f"{surface}_cmd"), m.data_units.get(surface)
        if u_cmd != u_out:
            raise _UserError(f"{m.path}: {surface}_cmd is in {m.units.get(f'{surface}_cmd')} "
                             f"and {surface} in {m.units.get(surface)}: a servo's command "
                             "and deflection must be the same quantity")
        if angles and u_out != "rad":
            raise _UserError(f"{m.path}: column {surface}: unit {m.units.get(surface)!r} is "
                             "not an angle; --rate-limit measures deg/s of angles (deg or rad)")
    return surface


def _bench_truth(runs):
    """The servo the runs were simulated with (their sidecars' one ``truth``), or None."""
    from .actuator import Servo

    truths = [m.truth for m in runs]
    if not truths[0] or any(t != truths[0] for t in truths):
        return None
    try:
        return Servo.from_metadata(truths[0])
    except SidlibError:                   # a truth of something else: not shown
        return None


def _cmd_servo(args):
    big_files = args.rate_limit or []
    out = (_out_path(args.json, *args.bench, *big_files, overwrite=args.overwrite)
           if args.json else None)
    from .bench import (bench_signals, fit_servo, frequency_response_estimate,
                        measured_rate_limit, servo_document)

    if args.position_limit is not None and not (math.isfinite(args.position_limit)
                                                and args.position_limit > 0):
        raise _UserError(f"--position-limit {args.position_limit:g}: give the servo's "
                         "position limit, a positive number of degrees")
    runs = [_bench_record(p) for p in args.bench]
    surface = _bench_surface(runs, args.surface, angles=args.rate_limit is not None)
    big = [_bench_record(p) for p in big_files]
    if big:
        _bench_surface(big, surface, angles=True)
    cmd, meas, fs = bench_signals(runs, surface)
    if args.band is not None and args.band[1] > fs / 2:
        raise _UserError(f"--band {args.band[0]:g} {args.band[1]:g}: the upper edge is above "
                         f"the Nyquist frequency {fs / 2:g} Hz of the records ({fs:g} Hz "
                         "sampling)")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit = fit_servo(frequency_response_estimate(cmd, meas, fs), band_hz=args.band,
                        fit_delay=args.fit_delay, fit_gain=args.fit_gain)
        rate = None
        if args.rate_limit is not None:
            rate = measured_rate_limit(*(bench_signals(big, surface) if big else
                                         (cmd, meas, fs)), servo=fit.servo)
    said = []
    for w in caught:                 # the fit's warnings, as every command prints them
        warnings.showwarning(w.message, w.category, w.filename, w.lineno)
        said.append(str(w.message).splitlines()[0])
    with _pandas_display():
        truth = _bench_truth(runs)
        table = fit.summary(truth=truth)
        table = table[["estimate", "std_error", "unit"]
                      + (["truth", "error_in_se"] if truth is not None else [])]
        print(table.to_string(float_format=lambda v: f"{v:.6g}"))
    fr = fit.freq_response
    print(f"surface: {surface}  runs: {len(runs)}  band: {fit.band_hz[0]:.3f}–"
          f"{fit.band_hz[1]:.3f} Hz  frequencies: {fit.n_freq}  averages: {fr.n_averages}  "
          f"converged: {fit.converged}")
    print(f"residual variance: {fit.residual_variance:.3g} " + (
        "(about 1 when the model fits within the noise)" if fr.n_averages > 1 else
        "(one average: no measure of the noise, nor the standard errors; see the warning)"))
    if args.fit_delay:
        print(f"note: the delay ({fit.delay_s:.4g} s) is no sidecar 'actuator' key: the "
              "servo leaves it out; a model's time delay (tau_eta ...) estimates it")
    if rate is not None:
        where = f"{len(big)} large-amplitude run(s)" if big else "the fitted runs"
        if rate.measured:
            print(f"rate limit: {rate.rate_limit_dps:.4g} ± {rate.std_error_dps:.2g} deg/s "
                  f"(standard error, from {rate.n_plateaus} plateaus; binding in {where})")
        elif rate.binding:
            print(f"rate limit: binding in {where}, but too briefly to measure: "
                  f"{rate.rate_limit_dps:.4g} deg/s reads low, left out of the servo")
        else:
            print(f"rate limit: not binding in {where}: {rate.rate_limit_dps:.4g} deg/s is the "
                  "highest rate reached, a lower bound, left out of the servo")
    doc = servo_document(fit, rate_limit=rate, position_limit_deg=args.position_limit)
    print("servo: " + ", ".join(f"{k} {v:.6g}" for k, v in doc["servo"].items())
          + ("" if "gain" in doc["servo"] else " (gain 1 assumed: --fit-gain fits it)"))
    if out:
        doc.update(surface=surface, records=[str(p) for p in args.bench], warnings=said)
        if rate is not None:
            doc["rate_limit"]["records"] = [str(p) for p in big_files] or doc["records"]
        _write_json(doc, out)
        print(f"wrote {out}")
    return EXIT_OK


#: Exit status of a campaign none of whose runs succeeded, and of one stopped by Ctrl-C.
_EXIT_ALL_FAILED = 1
_EXIT_INTERRUPTED = 130

#: The files ``run_campaign`` writes into its folder...
_CAMPAIGN_FILES = ("spec.json", "results.parquet", "validation.parquet", "results.csv",
                   "validation.csv")
#: ... and the folders it writes into (each run's files; a notebook stage's).
_CAMPAIGN_DIRS = ("runs", "notebooks")


def _cmd_campaign(args):
    from .campaign import CampaignInterrupted, load_spec, run_campaign

    if not pathlib.Path(args.spec).is_file():
        raise _UserError(f"{args.spec}: no such sweep file")
    if args.workers is not None and args.workers < 1:
        raise _UserError(f"--workers: expected a positive integer, got {args.workers}")
    out = pathlib.Path(args.out).resolve()
    spec = pathlib.Path(args.spec).resolve()
    if spec in {out / n for n in _CAMPAIGN_FILES} or {out / d for d in _CAMPAIGN_DIRS} & set(
            spec.parents):
        raise _UserError(f"{args.spec}: refusing to overwrite an input file (the campaign "
                         f"writes it into {args.out})")
    try:
        res = run_campaign(load_spec(args.spec), args.out, workers=args.workers,
                           dask=args.dask, csv=args.csv)
    except CampaignInterrupted as stop:    # Ctrl-C: what is saved, and how to go on
        print(f"interrupted: {stop.saved} of {stop.total} runs saved in {stop.out_dir}; "
              "the same command resumes", file=sys.stderr)
        return _EXIT_INTERRUPTED
    except KeyboardInterrupt:              # before the runs started, or after they ended
        print(f"interrupted: the runs saved in {args.out} are kept; the same command resumes",
              file=sys.stderr)
        return _EXIT_INTERRUPTED
    if res.all_failed:   # nothing to analyse: the line, with the first run's error, on stderr
        print(f"sidlib campaign: error: {res.summary_line()}", file=sys.stderr)
        return _EXIT_ALL_FAILED
    print(res.summary_line())
    return EXIT_OK


def _cmd_validate(args):
    read = dict(files=(args.model_json, args.compat, _servo_file(args.servo)),
                overwrite=args.overwrite)
    out = _out_path(args.json, args.maneuver, **read) if args.json else None
    plot = _out_path(args.plot, args.maneuver, figure=True, **read) if args.plot else None
    if out is not None and plot is not None and out.resolve() == plot.resolve():
        raise _UserError(f"{out}: --json and --plot name the same file")
    from .io import read_maneuver
    from .results import EstimationResult
    from .validation import validate

    res = EstimationResult.from_json(args.model_json)
    if res.model_object is None:
        raise _UserError(f"{args.model_json}: not an estimate with a model definition "
                         "(write it with 'sidlib estimate ... --json')")
    m = read_maneuver(args.maneuver)
    model = res.model_object
    have = set(m.data.columns)
    missing = ([c for c in model.inputs if not {c, f"{c}_cmd"} & have]
               + [c for c in model.outputs if c not in have])
    if missing:
        raise _UserError(f"{m.path}: the record lacks the model's column(s) "
                         f"{', '.join(missing)} (model {res.model}: inputs "
                         f"{', '.join(model.inputs)}; outputs {', '.join(model.outputs)})")
    v = validate(res, m, compat=args.compat, servo=args.servo, estimate_x0=args.estimate_x0,
                 detrend=not args.no_detrend)
    with _pandas_display():
        table = v.summary()
        print(table.to_string(float_format=lambda x: f"{x:.4g}", formatters={
            c: _r2_text for c in table.columns if str(c).startswith("r2")}))
    print(f"model {v.model or 'model'} identified from {v.identification_record or '?'}, "
          f"predicting {v.record}; re-estimated on the record: "
          f"{', '.join(v.estimated) or 'nothing'}")
    for o, why in v.flagged.items():
        print(f"flagged: {o}: {why}")
    if not v.flagged:
        own = any("not a prediction" in w for w in v.warnings)
        print("flagged: none" + ((" (but no prediction: see the warning)" if own else
                                  " (but see the warning)") if v.warnings else ""))
    if out:
        _write_json(v.to_dict(), out)
        print(f"wrote {out}")
    if plot:
        _validation_figure(v, plot)
        print(f"wrote {plot}")
    return EXIT_OK


#: R² below this prints as "< -1000": a prediction that bad has no digits worth reading.
_R2_FLOOR = -1e3


def _r2_text(v):
    """R² for a table: four digits, or ``< -1000`` for a prediction far off the data."""
    return f"< {_R2_FLOOR:g}" if v < _R2_FLOOR else f"{v:.4g}"


def _validation_figure(v, path):
    import matplotlib  # the command line loads matplotlib only to write a figure
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # (same reason)
    from .plotting.validation import plot_validation

    fig = plot_validation([v], kind="both")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=150, format=_figure_format(path))
    plt.close(fig)


def _cmd_book(args):
    from .book import book_dir, run_book

    out = pathlib.Path(args.out).resolve()
    nb_dir = pathlib.Path(args.notebooks or book_dir()).resolve()
    if {out / "notebooks", out / "artefacts"} & {nb_dir, *nb_dir.parents}:
        raise _UserError(f"{args.notebooks or nb_dir}: refusing to overwrite an input file "
                         f"(the book writes its notebooks into {args.out})")

    def value(text):  # JSON when it parses (2.5, true, [0.1, 3]), else the string itself
        try:
            return json.loads(text)
        except ValueError:
            return text

    params = {name: value(text) for name, text in args.parameter or []}
    book = run_book(args.out, smoke=args.smoke, only=args.only, parameters=params,
                    notebook_dir=args.notebooks, jobs=args.jobs)
    print(book.summary())
    for ch in book.failed:
        print(f"sidlib book: error: {ch.name}: {ch.error}", file=sys.stderr)
    return 1 if book.failed else EXIT_OK


class _pandas_display:
    def __enter__(self):
        import pandas as pd  # the command line loads pandas only for commands that print tables
        self._ctx = pd.option_context("display.width", 200, "display.max_columns", 20)
        self._ctx.__enter__()

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)


# -- parser -------------------------------------------------------------------

class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _model_spec(text):
    """``--model``: a rig model name, a ``.toml`` file or ``file.py:function``."""
    if text in ("pitch", "yaw", "roll") or text.endswith(".toml") or ".py:" in text:
        return text
    raise argparse.ArgumentTypeError(f"{text!r} is not pitch, yaw, roll, a MODEL.toml file "
                                     "or path/to/file.py:function")


class _BandAction(argparse.Action):
    """``--band F0 F1``: the estimators' rule, the same for check and estimate."""

    def __call__(self, parser, namespace, values, option_string=None):
        f0, f1 = values
        if not (math.isfinite(f0) and math.isfinite(f1) and 0 < f0 < f1):
            parser.error(f"--band {f0:g} {f1:g}: the band must satisfy 0 < F0 < F1 [Hz] "
                         "(the estimators fit no zero frequency)")
        setattr(namespace, self.dest, values)


def _band(parser):
    parser.add_argument("--band", nargs=2, type=float, metavar=("F0", "F1"),
                        action=_BandAction, help="frequency band [Hz], 0 < F0 < F1 "
                        "(default 2/T to 3 Hz)")


def _json_out(parser):
    parser.add_argument("--json", metavar="OUT",
                        help="write the result as JSON (refuses an existing file)")
    parser.add_argument("--overwrite", action="store_true",
                        help="let --json replace an existing file (never an input)")


def _servo_option(parser):
    parser.add_argument("--servo", type=_servo_spec, metavar="paper|none|SERVO.json",
                        help="actuator for command columns when the sidecar gives none: "
                             "'paper' (Eq. 13 servo), 'none' (the command is the deflection) "
                             "or SERVO.json (yours, from 'sidlib servo --json')")


def build_parser():
    """The argument parser of the ``sidlib`` command."""
    from . import __version__

    p = _Parser(prog="sidlib", description="Aircraft system identification from dynamic "
                "test data (wind-tunnel rig and flight test).")
    p.add_argument("--version", action="version", version=f"sidlib {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    s = sub.add_parser("check", help="validate a maneuver file (CSV + JSON sidecar)")
    s.add_argument("maneuver", help="MANEUVER.csv")
    _band(s)
    s.set_defaults(func=_cmd_check)

    s = sub.add_parser("simulate", help="fly the virtual rig: maneuvers into a folder")
    s.add_argument("--campaign", help="write a whole campaign, e.g. 'hawk'")
    s.add_argument("--axis", choices=["pitch", "yaw", "roll"])
    s.add_argument("--shape", help="input shape: doublet, 3-2-1-1, 1-1-2-3, 1-1-2")
    s.add_argument("--pulse-width", type=float, help="pulse width Δt [s] (default: the paper's)")
    s.add_argument("--amplitude", type=float, help="command amplitude [deg]")
    s.add_argument("--duration", type=float, help="record length [s]")
    s.add_argument("--turbulence", type=float, default=0.0, help="turbulence intensity (0: off)")
    s.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    s.add_argument("--name", help="file stem for a single maneuver")
    s.add_argument("--out", required=True, help="output folder")
    s.add_argument("--overwrite", action="store_true", help="replace existing files")
    s.set_defaults(func=_cmd_simulate)

    s = sub.add_parser("compat", help="data compatibility check: gyro scale factors and biases")
    s.add_argument("maneuver", help="MANEUVER.csv")
    s.add_argument("--kinematics", choices=["linear", "nonlinear"], default="linear",
                   help="Eqs. 9-11 (linear, default) or 6-8 (nonlinear)")
    s.add_argument("--smooth", action="store_true", help="smooth the gyros first (Fourier smoothing)")
    s.add_argument("--gyros", nargs="+", choices=["p", "q", "r"],
                   help="gyros to calibrate (default: every gyro present; the scale factor "
                        "of an axis the maneuver barely moves is poorly determined)")
    _json_out(s)
    s.set_defaults(func=_cmd_compat)

    s = sub.add_parser("estimate", help="estimate stability and control derivatives")
    s.add_argument("maneuver", help="MANEUVER.csv")
    s.add_argument("--model", required=True, metavar="MODEL", type=_model_spec,
                   help="pitch, yaw or roll (the rig models), a MODEL.toml file, or "
                        "path/to/file.py:factory (a function returning the model)")
    _servo_option(s)
    s.add_argument("--airspeed", type=float, metavar="M_S",
                   help="airspeed [m/s] of the pitch and yaw models when the record's "
                        "sidecar gives none (a generic record); an error on other models "
                        "and when it differs from the sidecar's")
    s.add_argument("--method", default="fdoe", choices=["fdoe", "fdee", "tdoe", "fem"],
                   help="frequency-domain output error (default), equation error, "
                        "time-domain output error, or filter error (process noise)")
    _band(s)
    s.add_argument("--df", type=float, default=0.02, help="frequency resolution [Hz] (default 0.02)")
    s.add_argument("--compat", metavar="COMPAT.json", help="gyro corrections from 'sidlib compat'")
    s.add_argument("--boundary", action="store_true",
                   help="fdoe: also estimate the initial and final states, for a record that "
                        "does not start and end at rest")
    s.add_argument("--bias", nargs="+", metavar="OUTPUT",
                   help="tdoe and fem: also estimate a constant bias of these outputs "
                        "(parameters bias_OUTPUT)")
    s.add_argument("--hold", choices=["foh", "zoh"],
                   help="fem: the input between samples, linearly interpolated (foh, the "
                        "default) or held (zoh: a digital controller's command)")
    s.add_argument("--estimate-x0", nargs="+", metavar="STATE",
                   help="tdoe: also estimate the initial value of these states (parameters "
                        "x0_STATE), for a record that starts in motion (with --no-detrend)")
    s.add_argument("--no-detrend", action="store_true",
                   help="take the signals as recorded, not about their trim (the mean before "
                        "the input starts)")
    _json_out(s)
    s.set_defaults(func=_cmd_estimate)

    s = sub.add_parser("validate", help="predict a maneuver with an identified model "
                       "(Figs. 12-13): residuals and fit metrics")
    s.add_argument("model_json", metavar="MODEL.json", help="what 'sidlib estimate --json' wrote")
    s.add_argument("maneuver", help="MANEUVER.csv to predict (e.g. a 1-1-2 run)")
    s.add_argument("--compat", metavar="COMPAT.json", help="gyro corrections from 'sidlib compat'")
    _servo_option(s)
    s.add_argument("--estimate-x0", action="store_true",
                   help="also re-estimate the initial state on the record (one that starts in "
                        "motion; with --no-detrend)")
    s.add_argument("--no-detrend", action="store_true",
                   help="take the signals as recorded, not about their trim")
    s.add_argument("--json", metavar="OUT",
                   help="write the validation as JSON (refuses an existing file)")
    s.add_argument("--plot", metavar="OUT.png",
                   help="write measured vs predicted and the residual spectra (Figs. 12-13)")
    s.add_argument("--overwrite", action="store_true",
                   help="let --json/--plot replace an existing file (never an input)")
    s.set_defaults(func=_cmd_validate)

    s = sub.add_parser("servo", help="fit a servo to bench sweeps: wn, zeta (gain, delay, "
                       "rate limit) into a SERVO.json for estimate --servo")
    s.add_argument("bench", nargs="+", metavar="BENCH.csv",
                   help="bench runs (sidecar axis 'bench', or generic records), of equal "
                        "length and rate: <surface>_cmd and the measured <surface>")
    s.add_argument("--surface", metavar="NAME",
                   help="the surface benched (default: the one the records have)")
    s.add_argument("--band", nargs=2, type=float, metavar=("F0", "F1"), action=_BandAction,
                   help="frequency band fitted [Hz], 0 < F0 < F1 (default: the band the "
                        "command excites, up to 0.8 of Nyquist)")
    s.add_argument("--fit-delay", action="store_true", help="also fit a pure delay [s]")
    s.add_argument("--fit-gain", action="store_true",
                   help="also fit the static gain (default: 1, assumed)")
    s.add_argument("--rate-limit", nargs="*", metavar="LARGE.csv",
                   help="measure the rate limit [deg/s] against the fitted servo, in these "
                        "large-amplitude runs (none named: in the fitted runs); written to "
                        "the servo only when it binds")
    s.add_argument("--position-limit", type=float, metavar="DEG",
                   help="the servo's position limit [deg], if known (a sweep does not "
                        "measure it; left out otherwise)")
    _json_out(s)
    s.set_defaults(func=_cmd_servo)

    s = sub.add_parser("campaign", help="run a parameter sweep (TOML) on a process pool or "
                       "Dask, resumable, into DIR/results.parquet")
    s.add_argument("spec", metavar="SPEC.toml", help="sweep file")
    s.add_argument("--out", required=True, metavar="DIR",
                   help="campaign folder (re-run the same command to resume)")
    s.add_argument("--workers", type=int, help="worker processes (default: every CPU)")
    s.add_argument("--dask", metavar="local|ADDRESS",
                   help="run on a Dask LocalCluster ('local') or the scheduler at ADDRESS")
    s.add_argument("--csv", action="store_true", help="also write results.csv")
    s.set_defaults(func=_cmd_campaign)

    s = sub.add_parser("book", help="execute every notebook; tables and figures under build/")
    s.add_argument("--out", default="build", help="output folder (default build/)")
    s.add_argument("--smoke", action="store_true", help="short records and small Monte Carlo counts")
    s.add_argument("--only", nargs="*", metavar="NB", help="notebook stems or prefixes, e.g. 03")
    s.add_argument("-p", "--parameter", nargs=2, action="append", metavar=("NAME", "VALUE"),
                   help="set a notebook parameter in every notebook that declares it "
                        "(VALUE as JSON, else a string); repeatable")
    s.add_argument("--notebooks", metavar="DIR", help="folder of the notebooks (default book/)")
    s.add_argument("-j", "--jobs", type=int, metavar="N",
                   help="notebooks executed at once (default: one per core)")
    s.set_defaults(func=_cmd_book)
    return p


_PARSERS = []


def _parser():
    """The parser, built once per process (argparse set-up costs more than a fit)."""
    if not _PARSERS:
        _PARSERS.append(build_parser())
    return _PARSERS[0]


def main(argv=None):
    """Run the command line.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0 on success, 2 on bad input.
    """
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_usage(sys.stderr)
        print("sidlib: error: give a command (sidlib --help lists them)", file=sys.stderr)
        return EXIT_USAGE
    _SEEN.clear()
    old = warnings.showwarning
    warnings.showwarning = _warn_line
    try:
        return args.func(args)
    except (SidlibError, _UserError, FileNotFoundError, FileExistsError,
            IsADirectoryError, PermissionError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"sidlib {args.command}: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    finally:
        warnings.showwarning = old


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
