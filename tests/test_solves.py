from acteach import store
from acteach.experiments import get_spec


def test_bmcsp_a_at_its_full_spec_solves_cartpole_with_seed_0():
    """The stored run, which tests/test_stored_results.py retrains bit for bit."""
    spec = get_spec("BMCSP-A")
    stored = store.stored_files()[spec.key()]
    result = stored.runs[0]
    assert result.epochs == 30 and result.diverged_at is None
    assert result.final_return() >= 195, result.average_return
    assert result.solved() and result.epochs_to_solve() is not None
