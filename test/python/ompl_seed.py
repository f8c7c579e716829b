"""Seeds OMPL's random generators for a test process, so reworks plan the same way on every run.

OMPL draws the seed of every generator from one process-wide generator, whose own seed (ompl::RNG::setSeed) only
counts when it is set before the first generator exists; there is no Python binding for it, so it is called in the
libompl that multi_arm_planner._core loaded, through its C++ symbol. ompl::RNG::getSeed answers the seed in force:
if it is not ours, planning had already started and the seed came too late.
"""
import ctypes

import multi_arm_planner  # noqa: F401  (its C++ core loads libompl into the process)

_SET_SEED = "_ZN4ompl3RNG7setSeedEm"  # static void ompl::RNG::setSeed(std::uint_fast32_t)
_GET_SEED = "_ZN4ompl3RNG7getSeedEv"  # static std::uint_fast32_t ompl::RNG::getSeed()


def _loaded_libompl():
    with open("/proc/self/maps") as maps:
        paths = {line.split()[-1] for line in maps if "/libompl.so" in line}
    assert len(paths) == 1, f"expected one libompl in the process, found {sorted(paths)}"
    return ctypes.CDLL(paths.pop())


def seed_ompl(seed):
    """Sets OMPL's seed for this process; raises RuntimeError when OMPL has already drawn seeds."""
    lib = _loaded_libompl()
    set_seed, get_seed = getattr(lib, _SET_SEED), getattr(lib, _GET_SEED)
    set_seed.argtypes, set_seed.restype = [ctypes.c_ulong], None
    get_seed.argtypes, get_seed.restype = [], ctypes.c_ulong
    set_seed(seed)
    if get_seed() != seed:
        raise RuntimeError(f"OMPL had drawn seeds before seed_ompl({seed}): its seed is {get_seed()}")
