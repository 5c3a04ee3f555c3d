"""Small summaries of timing samples (milliseconds)."""
import statistics


def summary(ms):
    """{median, min, max, q1, q3, n} of a list of milliseconds (empty list -> None)."""
    ms = [float(x) for x in ms]
    if not ms:
        return None
    if len(ms) >= 2:
        q1, _, q3 = statistics.quantiles(ms, n=4, method="inclusive")
    else:
        q1 = q3 = ms[0]
    return {"median_ms": round(statistics.median(ms), 4), "min_ms": round(min(ms), 4),
            "max_ms": round(max(ms), 4), "q1_ms": round(q1, 4), "q3_ms": round(q3, 4), "n": len(ms)}


def median(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def ratio(a, b):
    if a is None or b is None or b <= 0:
        return None
    return round(a / b, 3)


def spread(s):
    """'median [min–max]' ms of a summary() to three significant digits ('—' for None)."""
    return "—" if s is None else f"{s['median_ms']:.3g} [{s['min_ms']:.3g}–{s['max_ms']:.3g}]"
