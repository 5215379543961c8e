"""graspbag's runtime: a grasp policy on a tactile hand, one trial at a time.

The values in and out are those of `graspbag drive`'s JSON lines (docs/design.md §7): a
`Runtime.step` returns the dict drive prints for a probe, `Runtime.begin` the dict of a begin
line. Bad input raises ValueError (OSError for a policy file that cannot be read), a call out of
order RuntimeError. The TypedDicts below (Contact, Event, BeginReply, StepReply) and the
Literal aliases name the dicts' shapes for type checkers only: import them under
`if typing.TYPE_CHECKING:`.
"""

from collections.abc import Mapping, Sequence
from typing import Any, Literal, TypedDict, final

__all__ = [
    "CONTROLLER_TOPIC",
    "Hand",
    "MAX_CONTACTS",
    "MAX_PROBES",
    "Runtime",
    "TRIAL_TOPIC",
    "__version__",
]

__version__: str
TRIAL_TOPIC: str
"""The topic of TrialEvent messages: "/grasp/trial"."""
CONTROLLER_TOPIC: str
"""The topic of ControllerEvent messages: "/grasp/controller"."""
MAX_PROBES: int
"""The probes of a trial at most (50): after the last no action is asked."""
MAX_CONTACTS: int
"""The most contacts a probe may list."""

ContactSetName = Literal["T1", "T2", "12", "T12"]
FingerName = Literal["T", "1", "2"]

class _ContactRequired(TypedDict):
    finger: FingerName
    in_contact: bool
    position: Sequence[float]
    normal: Sequence[float]

class Contact(_ContactRequired, total=False):
    """One finger's measured contact, hand frame: position (m), unit outward normal (zeros when
    not in contact), normal force (N, default 0)."""

    normal_force: float

class _EventRequired(TypedDict):
    topic: str
    event: Literal["STARTED", "ACTIVATED", "CONVERGED", "ENDED"]
    probe_index: int

class Event(_EventRequired, total=False):
    """A §2a event to publish: `contact_set` for ACTIVATED and CONVERGED; `end_reason`, `mu0`
    (None when infinite or not computed) and `score` (None when not computed) for ENDED;
    `object` for STARTED when `begin` was given one."""

    contact_set: ContactSetName
    end_reason: Literal["terminated", "probe_limit"]
    mu0: float | None
    score: float | None
    object: Any

class BeginReply(TypedDict):
    trial_id: int
    first_controller: ContactSetName
    events: list[Event]

class _StepRequired(TypedDict):
    trial_id: int
    probe_index: int
    epsilon: float | None
    epsilon_dot: float | None
    converged: bool
    action: Literal["keep", "switch", "terminate"] | None
    contact_set: ContactSetName
    commands: dict[FingerName, list[float]]
    events: list[Event]
    fallbacks: int

class StepReply(_StepRequired, total=False):
    """The answer to a probe; `switch_to` only after a switch."""

    switch_to: ContactSetName

@final
class Runtime:
    """A grasp policy on the hand, one trial at a time.

    `policy` is "native", "explore", "always:T1" … "always:T12", "builtin:NAME", or the path of a
    policy.json (run with the file's controller settings); `seed` is the session seed of trials
    begun without one (a trial's own seed is derived from it and its id, as `graspbag simulate
    --seed` derives it).
    """

    def __new__(cls, policy: str, seed: int = 0) -> Runtime: ...
    def begin(
        self,
        trial_id: int,
        seed: int | None = None,
        first_controller: ContactSetName | None = None,
        object: Mapping[str, Any] | None = None,
    ) -> BeginReply:
        """Begins trial `trial_id` (abandoning one still running): STARTED and ACTIVATED."""

    def step(self, contacts: Sequence[Contact]) -> StepReply:
        """The running trial's next probe, every finger's measured contact; the probe that ends
        the trial carries ENDED."""

    @property
    def fallbacks(self) -> int:
        """The policy's fallbacks so far (0 for the built-ins)."""

    @property
    def policy(self) -> str:
        """The policy as given."""

    @property
    def seed(self) -> int:
        """The session seed of trials begun without one."""

    @property
    def trial_id(self) -> int | None:
        """The running trial, or None."""

    @property
    def controller_settings(self) -> dict[str, float]:
        """δ, ℓ, gains and curvature prior, as in a policy file's "controller"."""

class JointTarget(TypedDict):
    """One finger's joint target: its joints (radians, palm first, within their limits), whether
    the commanded fingertip was out of reach (the joints are then the nearest it reaches), and
    how far (m) the fingertip there stays from the commanded one."""

    joints: list[float]
    clamped: bool
    error: float

@final
class Hand:
    """A hand of kinematic chains: joint targets for the runtime's commanded fingertip
    displacements.

    `description` is the path of a world document with a hand of kinematic chains, or of its
    `hand` object alone (the URDF read relative to the file). Within a trial each target is
    reached from the last ones (or from the joints last reported); `begin` starts a new trial.
    """

    def __new__(cls, description: str) -> Hand: ...
    def begin(self) -> None:
        """A new trial: its first targets are placed from the middle of the joint ranges."""

    def report(self, joints: Mapping[FingerName, Sequence[float]]) -> None:
        """The hand's measured joints, every finger's: the next targets are reached from them."""

    def joint_targets(
        self, contacts: Sequence[Contact], commands: Mapping[FingerName, Sequence[float]]
    ) -> dict[FingerName, JointTarget]:
        """The joint targets of a step's "commands" from the same probe's contacts; a command
        whose finger has no finite contact gets none."""

    @property
    def joint_names(self) -> dict[FingerName, list[str]]:
        """Each finger's joint names, palm first."""
