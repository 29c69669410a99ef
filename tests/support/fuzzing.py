"""What the fuzz tests share: their example count, and byte-level mutations of real input.

``FUZZ`` gives each fuzz test 200 examples in the normal suite and the profile's count
when that is more (10000 under ``make fuzz``, ``HYPOTHESIS_PROFILE=fuzz``); the modules
carry ``pytest.mark.fuzz``, which ``make fuzz`` selects.
"""

from __future__ import annotations

from hypothesis import settings
from hypothesis import strategies as st

NORMAL_SUITE_EXAMPLES = 200
FUZZ = settings(max_examples=max(NORMAL_SUITE_EXAMPLES, settings.default.max_examples))


@st.composite
def mutated(draw: st.DrawFn, seeds: st.SearchStrategy[bytes]) -> bytes:
    """One of ``seeds`` with bytes flipped, cut, inserted or a span repeated."""
    data = bytearray(draw(seeds))
    for _ in range(draw(st.integers(1, 4))):
        edit = draw(st.sampled_from(("flip", "cut", "insert", "repeat")))
        at = draw(st.integers(0, len(data)))
        if edit == "flip" and at < len(data):
            data[at] ^= 1 << draw(st.integers(0, 7))
        elif edit == "cut":
            data = data[:at] + data[at + draw(st.integers(1, 64)) :]
        elif edit == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=32))
        elif edit == "repeat":
            data[at:at] = data[at : at + draw(st.integers(1, 64))]
    return bytes(data)
