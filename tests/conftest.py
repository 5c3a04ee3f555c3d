# --- hypothesis profiles (rasterizer equivalence tests) -------------------------------------
# "ci" is the default: few examples, no deadline (the fast path JIT-compiles on first use).
# "deep" is for nightly runs: select it with `pytest --hypothesis-profile=deep`.
from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "ci", max_examples=12, deadline=None, derandomize=True, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile(
    "deep", max_examples=400, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.load_profile("ci")
