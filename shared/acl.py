"""Who may say and hear what: the access-control table of a secure cell, and its Zenoh ACL.

:data:`PRINCIPALS` lists, for every identity that joins a secure cell, the topics it publishes,
subscribes to, queries and answers. It is the one source of the router's ACL
(:func:`access_control`): with ``default_permission: deny``, anything not granted here is
dropped by the router, silently (a denied put raises nothing on the publisher's side).

What a grant becomes, seen from the router (ingress: from the principal; egress: to it):

- publish a key: ingress ``put``, and egress ``declare_subscriber`` (a client publisher only
  sends when it knows of a matching subscriber);
- subscribe to a key: ingress ``declare_subscriber``, egress ``put``;
- query a key: ingress ``query``, egress ``declare_queryable`` and ``reply``;
- answer a key: ingress ``declare_queryable`` and ``reply`` on its own key, egress ``query``
  on the topic's pattern (a query on ``*/status`` must reach the queryable of ``har/status``);
- a service declares its liveliness token ``alive/<name>`` and answers ``<name>/status``;
- watching liveliness: ingress ``liveliness_query`` and ``declare_liveliness_subscriber``,
  egress ``liveliness_token``, on ``alive/*``.

A rule's key expression must include the message's: a subscriber on ``wearable/*/imu`` needs a
rule on ``wearable/*/imu`` (or ``wearable/**``), not on ``wearable/operator/imu``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from tandem.config import ACL_SUBJECTS
from tandem.messages import ALIVE_KEY, TOPICS, Topic


@dataclass(frozen=True)
class Principal:
    """One identity of a secure cell and what it may do on the bus.

    Attributes:
        name: User name and certificate common name; for a service, its service name.
        summary: Who uses this identity.
        publishes: Topics it puts on.
        subscribes: Topics it subscribes to.
        queries: Topics it sends queries on.
        answers: Topics it declares a queryable on.
        service: Whether it runs as a service: liveliness token and ``<name>/status``.
        watches_alive: Whether it watches (or asks for) the liveliness tokens of everyone.
    """

    name: str
    summary: str
    publishes: tuple[Topic[Any], ...] = ()
    subscribes: tuple[Topic[Any], ...] = ()
    queries: tuple[Topic[Any], ...] = ()
    answers: tuple[Topic[Any], ...] = ()
    service: bool = True
    watches_alive: bool = False


PRINCIPALS: tuple[Principal, ...] = (
    Principal(
        "sim",
        "the robot backend (MuJoCo or kinematic); a bridge to a real robot",
        publishes=(TOPICS.joint_state, TOPICS.world_objects, TOPICS.clock),
        subscribes=(TOPICS.joint_command, TOPICS.human_hand),
        answers=(TOPICS.describe,),
    ),
    Principal(
        "har",
        "gesture recognition; also `tandem inject gesture`",
        publishes=(TOPICS.gesture,),
        subscribes=(TOPICS.imu, TOPICS.clock),
        watches_alive=True,
    ),
    Principal(
        "controller",
        "the task-priority controller",
        publishes=(TOPICS.joint_command, TOPICS.robot_feedback),
        subscribes=(
            TOPICS.joint_state,
            TOPICS.world_objects,
            TOPICS.human_hand,
            TOPICS.robot_command,
        ),
        queries=(TOPICS.describe,),
    ),
    Principal(
        "planner",
        "the cooperation planner",
        publishes=(TOPICS.planner_state, TOPICS.suggestion, TOPICS.robot_command),
        subscribes=(TOPICS.gesture, TOPICS.robot_feedback, TOPICS.clock),
        answers=(
            TOPICS.planner_state_query,
            TOPICS.planner_unblock,
            TOPICS.planner_pause,
            TOPICS.planner_resume,
            TOPICS.planner_restart,
        ),
        watches_alive=True,
    ),
    Principal(
        "console",
        "the operator console (`tandem console`): shows the cell, stops the robot",
        publishes=(TOPICS.robot_command, TOPICS.gesture),
        subscribes=(
            TOPICS.planner_state,
            TOPICS.suggestion,
            TOPICS.gesture,
            TOPICS.robot_command,
            TOPICS.robot_feedback,
            TOPICS.world_objects,
            TOPICS.human_hand,
            TOPICS.joint_state,
            TOPICS.clock,
        ),
        queries=(
            TOPICS.planner_state_query,
            TOPICS.describe,
            TOPICS.planner_pause,
            TOPICS.planner_resume,
            TOPICS.planner_restart,
            TOPICS.planner_unblock,
            TOPICS.status,
        ),
        watches_alive=True,
    ),
    Principal(
        "human",
        "the simulated person (wearable and hand), `tandem inject imu`",
        publishes=(TOPICS.imu, TOPICS.human_hand),
        subscribes=(TOPICS.planner_state, TOPICS.gesture, TOPICS.world_objects, TOPICS.clock),
        queries=(TOPICS.planner_state_query, TOPICS.describe),
    ),
    Principal(
        "recorder",
        "films a run (`tandem demo --record`)",
        subscribes=(TOPICS.joint_state, TOPICS.world_objects, TOPICS.human_hand, TOPICS.clock),
    ),
    Principal(
        "foxglove",
        "the live Foxglove bridge (`tandem foxglove`): hears every published key",
        subscribes=(
            TOPICS.imu,
            TOPICS.human_hand,
            TOPICS.gesture,
            TOPICS.planner_state,
            TOPICS.suggestion,
            TOPICS.robot_command,
            TOPICS.robot_feedback,
            TOPICS.joint_command,
            TOPICS.joint_state,
            TOPICS.world_objects,
        ),
        service=False,
    ),
    Principal(
        "observer",
        "read-only tools: `tandem demo`'s timeline, `tandem status`",
        subscribes=(
            TOPICS.gesture,
            TOPICS.planner_state,
            TOPICS.robot_command,
            TOPICS.robot_feedback,
            TOPICS.world_objects,
            TOPICS.human_hand,
            TOPICS.clock,
        ),
        queries=(TOPICS.planner_state_query, TOPICS.status),
        service=False,
        watches_alive=True,
    ),
)


def find_principal(name: str) -> Principal:
    """The principal called ``name``; raises KeyError naming the known ones."""
    for principal in PRINCIPALS:
        if principal.name == name:
            return principal
    known = ", ".join(principal.name for principal in PRINCIPALS)
    raise KeyError(f"unknown principal {name!r}; known: {known}")


def grants(principal: Principal) -> list[tuple[str, str, tuple[str, ...]]]:
    """``(flow, message, relative keys)`` the router allows for ``principal``."""
    own = {"service": principal.name}
    published = _keys(principal.publishes)
    subscribed = _keys(principal.subscribes)
    queried = _keys(principal.queries)
    answered = tuple(topic.resolve(**own) for topic in principal.answers)
    answered_patterns = _keys(principal.answers)
    if principal.service:
        answered += (TOPICS.status.resolve(**own),)
        answered_patterns += (TOPICS.status.resolve(),)
    table = [
        ("ingress", "put", published),
        ("egress", "declare_subscriber", published),
        ("ingress", "declare_subscriber", subscribed),
        ("egress", "put", subscribed),
        ("ingress", "query", queried),
        ("egress", "declare_queryable", queried),
        ("egress", "reply", queried),
        ("ingress", "declare_queryable", answered),
        ("ingress", "reply", answered),
        ("egress", "query", answered_patterns),
    ]
    if principal.service:
        table.append(("ingress", "liveliness_token", (ALIVE_KEY.format(service=principal.name),)))
    if principal.watches_alive:
        everyone = (ALIVE_KEY.format(service="*"),)
        table += [
            ("ingress", "liveliness_query", everyone),
            ("ingress", "declare_liveliness_subscriber", everyone),
            ("egress", "liveliness_token", everyone),
        ]
    return [(flow, message, keys) for flow, message, keys in table if keys]


def access_control(prefix: str, subjects: str = "usernames") -> dict[str, Any]:
    """The router's ``access_control`` section: deny by default, allow :data:`PRINCIPALS`.

    Args:
        prefix: Key prefix of the cell.
        subjects: How the router knows who is who: ``usernames`` (user-password
            authentication) or ``cert_common_names`` (mutual TLS).
    """
    if subjects not in ACL_SUBJECTS:
        raise ValueError(f"subjects {subjects!r}: expected one of {', '.join(ACL_SUBJECTS)}")
    rules: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for principal in PRINCIPALS:
        ids = []
        for flow, message, keys in grants(principal):
            ids.append(f"{principal.name} {flow} {message}")
            rules.append(
                {
                    "id": ids[-1],
                    "permission": "allow",
                    "flows": [flow],
                    "messages": [message],
                    "key_exprs": sorted({f"{prefix}/{key}" for key in keys}),
                }
            )
        policies.append({"id": principal.name, "rules": ids, "subjects": [principal.name]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": p.name, subjects: [p.name]} for p in PRINCIPALS],
        "policies": policies,
    }


def _keys(topics: tuple[Topic[Any], ...]) -> tuple[str, ...]:
    """The topics' keys, every parameter a wildcard."""
    return tuple(topic.resolve() for topic in topics)
