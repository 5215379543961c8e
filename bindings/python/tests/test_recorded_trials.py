"""Feeding each trial's recorded probes to the Python runtime reproduces every logged decision
and every logged ControllerEvent and TrialEvent exactly (issue 11), for the replay fixture
(explore, seed 11) and for recordings `graspbag simulate` makes here under native, explore and
a learned policy (fixtures/replay/policy.json).

The release binary is `$GRASPBAG_BIN`, else `$CARGO_TARGET_DIR/release/graspbag`, else
target/release/graspbag (CI's `cargo test --release --workspace` builds it before interop).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import graspbag_runtime

sys.path.insert(0, str(Path(__file__).resolve().parent))
from recorded import LoggedTrial, read_trials, session_seed  # noqa: E402

REPO = Path(__file__).resolve().parents[3]
FIXTURE = REPO / 'fixtures/replay/recordings/explore-s11-0000'
POLICY_FILE = REPO / 'fixtures/replay/policy.json'
FINGERS_OF = {'T1': {'T', '1'}, 'T2': {'T', '2'}, '12': {'1', '2'}, 'T12': {'T', '1', '2'}}
TRIALS = 30
# Seed 8: the learned policy falls back once in those 30 trials.
SEEDS = {'native': 5, 'explore': 23, 'policy': 8}


def graspbag_binary() -> Path:
    if os.environ.get('GRASPBAG_BIN'):
        return Path(os.environ['GRASPBAG_BIN'])
    target = Path(os.environ.get('CARGO_TARGET_DIR', REPO / 'target'))
    if not target.is_absolute():
        target = REPO / target
    return target / 'release' / 'graspbag'


@pytest.fixture(scope='module')
def simulated(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, Any]]:
    """Recordings of `graspbag simulate --trials 30` under each policy and simulate's JSON
    summary, by policy name."""
    binary = graspbag_binary()
    if not binary.is_file():
        pytest.fail(f'{binary}: no release binary (run cargo build --release first, or set '
                    'GRASPBAG_BIN)')
    out = tmp_path_factory.mktemp('sim')
    policies = {'native': 'native', 'explore': 'explore', 'policy': str(POLICY_FILE)}
    recordings = {}
    for name, policy in policies.items():
        seed = SEEDS[name]
        # The planar world, whose seeds these are (the policy's was chosen for a fallback there).
        run = subprocess.run([str(binary), 'simulate', '--trials', str(TRIALS), '--policy',
                              policy, '--seed', str(seed), '--world', 'planar', '--out',
                              str(out / name), '--json'],
                             check=True, stdout=subprocess.PIPE)
        recording = out / name / f'{name}-s{seed}-0000'
        assert recording.is_dir(), sorted((out / name).iterdir())
        recordings[name] = (recording, json.loads(run.stdout))
    return recordings


def logged_choice(trial: LoggedTrial, k: int, last: int) -> tuple[str | None, str | None]:
    """The log's choice after probe k (docs/design.md §2a, "Reading the log back")."""
    if k == graspbag_runtime.MAX_PROBES - 1:
        return None, None
    for event, index, contact_set in trial.controller_events:
        if event == 'ACTIVATED' and index == k + 1:
            return 'switch', contact_set
    ended = trial.trial_events[-1]
    if k == last and ended['end_reason'] == 'terminated':
        return 'terminate', None
    return 'keep', None


def check_quality(ended: dict[str, Any]) -> None:
    """μ0 of the measured contacts (the log has the true contacts'): a number in [0, ∞) or None,
    and score = max(0, 1 − μ0) (None when not computed, 0 when μ0 is infinite)."""
    mu0, score = ended['mu0'], ended['score']
    if score is None:
        assert mu0 is None
        return
    assert mu0 is None or (isinstance(mu0, float) and 0.0 <= mu0 < math.inf), mu0
    assert score == (0.0 if mu0 is None else max(0.0, 1.0 - mu0)), (mu0, score)


def replay(runtime: graspbag_runtime.Runtime, trial: LoggedTrial, seed: int) -> dict[str, int]:
    """Drives `trial`'s recorded probes through `runtime`; asserts that everything it logged is
    reproduced. Returns what was compared."""
    where = f'trial {trial.trial_id}'
    assert [e['event'] for e in trial.trial_events] == ['STARTED', 'ENDED'], where
    assert trial.probe_indices == list(range(len(trial.probes))), where
    last = len(trial.probes) - 1
    logged_end = trial.trial_events[-1]

    begun = runtime.begin(trial.trial_id, seed=seed)
    assert begun['trial_id'] == trial.trial_id
    assert [e['event'] for e in begun['events']] == ['STARTED', 'ACTIVATED'], where
    events = [('ACTIVATED', 0, begun['first_controller'])]
    assert begun['events'][1]['contact_set'] == begun['first_controller']
    decisions = 0
    for k, contacts in enumerate(trial.probes):
        reply = runtime.step(contacts)
        at = f'{where}, probe {k}'
        assert reply['probe_index'] == k, at
        action, switch_to = logged_choice(trial, k, last)
        assert reply['action'] == action, f'{at}: {reply["action"]} but the log chose {action}'
        assert reply.get('switch_to') == switch_to, at
        decisions += action is not None
        ended = [e for e in reply['events'] if e['event'] == 'ENDED']
        for e in reply['events']:
            if e['event'] in ('ACTIVATED', 'CONVERGED'):
                assert e['topic'] == graspbag_runtime.CONTROLLER_TOPIC
                events.append((e['event'], e['probe_index'], e['contact_set']))
        assert reply['converged'] == any(e['event'] == 'CONVERGED' for e in reply['events']), at
        if k < last:
            assert not ended, f'{at}: the runtime ended the trial, the log goes on'
            assert set(reply['commands']) == FINGERS_OF[reply['contact_set']], at
        else:
            assert len(ended) == 1, f'{at}: the log ended the trial here, the runtime did not'
            assert ended[0]['topic'] == graspbag_runtime.TRIAL_TOPIC
            assert ended[0]['end_reason'] == logged_end['end_reason'], at
            assert ended[0]['probe_index'] == last, at
            assert reply['commands'] == {}, at
            check_quality(ended[0])
    assert events == trial.controller_events, f'{where}: events differ'
    assert runtime.trial_id is None, where
    return {'decisions': decisions, 'events': len(events) + 2}


def replay_recording(policy: str, recording: Path) -> dict[str, int]:
    """Replays every trial of `recording` through a runtime of `policy`, seeded with the
    recording's session seed; what was compared, and the runtime's fallbacks."""
    seed = session_seed(recording)
    runtime = graspbag_runtime.Runtime(policy, seed=seed)
    trials = read_trials(recording)
    assert trials, recording
    totals = {'trials': len(trials), 'decisions': 0, 'events': 0}
    for trial in trials:
        for key, n in replay(runtime, trial, seed).items():
            totals[key] += n
    totals['fallbacks'] = runtime.fallbacks
    return totals


def test_the_fixture_recording_is_reproduced() -> None:
    totals = replay_recording('explore', FIXTURE)
    assert totals['trials'] == 60 and totals['decisions'] > 2000
    switches = sum(1 for t in read_trials(FIXTURE) for e in t.controller_events
                   if e[0] == 'ACTIVATED' and e[1] > 0)
    assert switches > 0, 'explore switches: the fixture tests switches'


@pytest.mark.parametrize('name', ['native', 'explore', 'policy'])
def test_simulated_recordings_are_reproduced(simulated: dict[str, tuple[Path, Any]],
                                             name: str) -> None:
    policy = str(POLICY_FILE) if name == 'policy' else name
    recording, summary = simulated[name]
    assert session_seed(recording) == SEEDS[name]
    totals = replay_recording(policy, recording)
    assert totals['trials'] == TRIALS
    # The learned policy's fallbacks are simulate's (the built-ins have none).
    assert totals['fallbacks'] == summary.get('fallbacks', 0)
    if name == 'policy':
        assert totals['fallbacks'] > 0, "the seed was chosen for a fallback"


def test_a_wrong_seed_is_caught() -> None:
    """The check can fail: with another session seed, explore chooses other controllers."""
    runtime = graspbag_runtime.Runtime('explore', seed=12)
    with pytest.raises(AssertionError):
        for trial in read_trials(FIXTURE):
            replay(runtime, trial, 12)


def test_the_seed_is_read_from_the_metadata_record() -> None:
    assert session_seed(FIXTURE) == 11
