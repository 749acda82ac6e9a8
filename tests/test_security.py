"""A secure cell: certificates, passwords, TLS and the router's access control, with a real
``tandem router``, the real kinematic backend and real clients on loopback."""

from __future__ import annotations

import ast
import os
import stat
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from cryptography import x509

from support.bus import Recorder, start_service, stop_services
from support.demo import run_demo
from support.router import ROOT, free_port, wait_for, wait_port
from tandem.acl import PRINCIPALS, access_control, find_principal
from tandem.bus import Bus, BusError
from tandem.certs import make_secrets
from tandem.cli import main
from tandem.compose import compose_document
from tandem.config import BusConfig, ConfigError
from tandem.console.sessions import load_users, password_file
from tandem.launcher import die_with_parent
from tandem.messages import TOPICS, Gesture, ImuBatch, JointCommand, RobotCommand
from tandem.security import Secrets, SecureCell, secure_cell

NAMES = [principal.name for principal in PRINCIPALS]

CELL_CLOCK = ("shared/service.py", "follow_cell_clock")
"""Where a service under ``--sim-time`` subscribes to the cell's clock."""
SOURCES: dict[str, list[tuple[str, str | None]]] = {
    "sim": [("services/sim/service.py", None)],
    "har": [
        ("services/har/service.py", None),
        ("shared/inject.py", "inject_gesture"),
        CELL_CLOCK,
    ],
    "controller": [("services/controller/service.py", None)],
    "planner": [("services/planner/service.py", None), CELL_CLOCK],
    "console": [("services/console/service.py", None), CELL_CLOCK],
    "human": [
        ("services/human/service.py", None),
        ("shared/inject.py", "inject_imu"),
        CELL_CLOCK,
    ],
    "recorder": [("services/sim/recorder.py", None), CELL_CLOCK],
    "foxglove": [("shared/mcaplog/live.py", None)],
    "observer": [("services/human/demo.py", None), ("shared/status.py", None), CELL_CLOCK],
}
"""Where each principal's bus calls are: a file, or one function of it."""

CALLS = {
    "publisher": "publishes",
    "subscribe": "subscribes",
    "on": "subscribes",
    "query": "queries",
    "query_one": "queries",
    "queryable": "answers",
}


class SecureRouter:
    """A ``tandem router`` enforcing the ACL, on a free port, and its cell's settings."""

    def __init__(self, secrets: Secrets, mtls: bool = False) -> None:
        self.port = free_port()
        endpoint = f"tcp/127.0.0.1:{self.port}"
        base = BusConfig(connect=(endpoint,), listen=(endpoint,), prefix=f"secure{os.getpid()}")
        self.cell: SecureCell = secure_cell(base, secrets.directory, mtls)
        self.endpoint = self.cell.connect[0]
        self.process = subprocess.Popen(
            [sys.executable, "-m", "tandem", "router"],
            env=self.env("router"),
            stdin=subprocess.DEVNULL,
            preexec_fn=die_with_parent,
        )
        wait_port(self.port)

    def config(self, name: str) -> BusConfig:
        return self.cell.config(name)

    def env(self, name: str) -> dict[str, str]:
        """The environment of ``name`` (router or principal) in this cell."""
        return dict(os.environ, PYTHONUNBUFFERED="1") | self.cell.environment(name)

    def stop(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


@pytest.fixture(scope="module")
def secrets(tmp_path_factory: pytest.TempPathFactory) -> Secrets:
    return make_secrets(tmp_path_factory.mktemp("cell") / "secrets", NAMES)


@pytest.fixture(scope="module")
def secure(secrets: Secrets) -> Iterator[SecureRouter]:
    router = SecureRouter(secrets)
    yield router
    router.stop()


@pytest.fixture(scope="module")
def sim(secure: SecureRouter) -> Iterator[subprocess.Popen[str]]:
    process = start_service(
        secure.env("sim"), ("-m", "tandem.sim", "--headless", "--backend", "kinematic"), quiet=True
    )
    with Bus("probe", secure.config("observer")) as bus:
        assert wait_for(lambda: "sim" in bus.alive(0.5), 60.0), "the sim did not come up"
    yield process
    stop_services([process], stop_s=20.0)


def open_bus(config: BusConfig) -> Bus:
    return Bus("probe", config, connect_timeout_s=1.0)


def delivered(router: SecureRouter, sender: str, receiver: str, topic: Any, message: Any) -> bool:
    """Whether ``message`` put on ``topic`` with ``sender``'s credentials reaches a subscriber
    with ``receiver``'s, within half a second of tries."""
    received = threading.Event()
    with open_bus(router.config(receiver)) as inbound, open_bus(router.config(sender)) as outbound:
        inbound.subscribe(topic, lambda message, key: received.set())
        publisher = outbound.publisher(topic, wearer="operator")
        wait_for(publisher.matched, 0.5)
        deadline = time.monotonic() + 0.5
        while not received.is_set() and time.monotonic() < deadline:
            publisher.put(message)
            received.wait(0.05)
    return received.is_set()


# --- the table -----------------------------------------------------------------------------


def declarations(path: Path, function: str | None) -> dict[str, set[str]]:
    """The topics a source file (or one of its functions) hands to the bus, by grant."""
    tree = ast.parse(path.read_text())
    if function is not None:
        tree = next(
            node
            for node in ast.walk(tree)
            if isinstance(node, ast.FunctionDef) and node.name == function
        )
    found: dict[str, set[str]] = {grant: set() for grant in CALLS.values()}
    found |= {"watches_alive": set(), "service": set()}
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef) and any(
            isinstance(base, ast.Name) and base.id == "Service" for base in node.bases
        ):
            found["service"].add(node.name)
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)):
            continue
        name = node.func.attr
        if name in ("alive", "watch_alive", "on_liveliness"):
            found["watches_alive"].add(name)
        argument = node.args[0] if node.args else None
        if (
            name in CALLS
            and isinstance(argument, ast.Attribute)
            and isinstance(argument.value, ast.Name)
            and argument.value.id == "TOPICS"
        ):
            found[CALLS[name]].add(argument.attr)
    return found


@pytest.mark.parametrize("name", NAMES)
def test_the_table_grants_exactly_what_the_code_declares(name: str) -> None:
    principal = find_principal(name)
    declared: dict[str, set[str]] = {}
    for path, function in SOURCES[name]:
        for grant, topics in declarations(ROOT / path, function).items():
            declared.setdefault(grant, set()).update(topics)
    topic_names = {id(topic): attribute for attribute, topic in vars(TOPICS).items()}
    for grant in set(CALLS.values()):
        granted = {topic_names[id(topic)] for topic in getattr(principal, grant)}
        assert granted == declared[grant], f"{name} {grant}"
    assert principal.watches_alive == bool(declared["watches_alive"]), name
    assert principal.service == bool(declared["service"]), name


def test_every_principal_has_its_own_keys_only() -> None:
    acl = access_control("cell")
    rules = {rule["id"]: rule for rule in acl["rules"]}
    puts = {
        policy["id"]: {
            key
            for rule in policy["rules"]
            if rules[rule]["messages"] == ["put"] and rules[rule]["flows"] == ["ingress"]
            for key in rules[rule]["key_exprs"]
        }
        for policy in acl["policies"]
    }
    writers = {
        key: sorted(n for n, keys in puts.items() if key in keys)
        for key in set().union(*puts.values())
    }
    assert writers["cell/robot/joint_command"] == ["controller"]
    # the console's stop; its gestures, which it sends only in a test cell (docs/console.md)
    assert writers["cell/robot/command"] == ["console", "planner"]
    assert writers["cell/har/gesture"] == ["console", "har"]
    assert writers["cell/wearable/*/imu"] == ["human"]
    assert acl["default_permission"] == "deny"
    assert [subject["usernames"] for subject in acl["subjects"]] == [[name] for name in NAMES]


def test_the_documentation_lists_the_table() -> None:
    text = (ROOT / "docs" / "security.md").read_text()

    def keys(topics: tuple[Any, ...], name: str) -> str:
        return ", ".join(f"`{topic.resolve(service=name)}`" for topic in topics) or "-"

    for principal in PRINCIPALS:
        name = principal.name
        grants = (principal.publishes, principal.subscribes, principal.queries, principal.answers)
        row = " | ".join(keys(topics, name) for topics in grants).replace(
            f"`{name}/status`", "`*/status`"
        )
        assert f"| `{name}` | {row} |" in text, name


def test_the_secure_compose_override_mounts_only_each_ones_secrets(tmp_path: Path) -> None:
    out = tmp_path / "compose.secure.yaml"
    assert main(["compose", "--secure", "--file", str(out)]) == 0
    override = yaml.safe_load(out.read_text())
    assert override["services"].keys() == compose_document()["services"].keys()
    router = override["services"]["router"]
    assert router["command"] == ["tandem", "router"]
    assert router["environment"]["TANDEM_ACL"] == "usernames"
    assert router["environment"]["TANDEM_LISTEN"] == "tls/[::]:7447"
    files = override["secrets"]
    for name, container in override["services"].items():
        environment = container["environment"]
        principal = environment.get("TANDEM_USER", "router")
        assert principal == {"inject": "har"}.get(name, name.split("-")[0]), name
        mounted = {mount["target"] for mount in container["secrets"]}
        expected = {"ca.pem", f"{principal}.pem", f"{principal}.key"}
        expected |= {"users.txt"} if principal == "router" else {f"{principal}.password"}
        expected |= {"console-users.txt"} if principal == "console" else set()
        assert mounted == expected, name
        for mount in container["secrets"]:
            assert files[mount["source"]]["file"] == f".tandem/secrets/{mount['target']}"
            used = [*environment.values(), *container.get("command", [])]
            assert f"/run/secrets/{mount['target']}" in used
        if principal != "router":
            assert environment["TANDEM_CONNECT"] == "tls/router:7447"
    # the console's page asks for a login; the rest of its command is the base file's
    console = compose_document()["services"]["console"]["command"]
    login = ["--login", "/run/secrets/console-users.txt"]
    assert override["services"]["console"]["command"] == [*console, *login]
    others = [c for n, c in override["services"].items() if n not in ("console", "router")]
    assert all("command" not in container for container in others)


# --- secrets --------------------------------------------------------------------------------


def test_certs_are_private_verifiable_and_never_overwritten(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "secrets"
    assert main(["certs", "--out", str(out)]) == 0
    layout = Secrets(out)
    for path in layout.files(NAMES):
        private = path.suffix in (".key", ".password") or path == layout.users
        assert stat.S_IMODE(path.stat().st_mode) == (0o600 if private else 0o644), path
    assert stat.S_IMODE(out.stat().st_mode) == 0o700
    ca = x509.load_pem_x509_certificate(layout.ca.read_bytes())
    router = x509.load_pem_x509_certificate(layout.certificate("router").read_bytes())
    router.verify_directly_issued_by(ca)
    names = router.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert {"localhost", "router"} <= set(names.get_values_for_type(x509.DNSName))
    assert "127.0.0.1" in {str(a) for a in names.get_values_for_type(x509.IPAddress)}
    har = x509.load_pem_x509_certificate(layout.certificate("har").read_bytes())
    har.verify_directly_issued_by(ca)
    assert har.subject.rfc4514_string() == "CN=har"
    users = dict(line.split(":") for line in layout.users.read_text().splitlines())
    assert set(users) == set(NAMES)
    assert users["har"] == layout.password("har").read_text().strip()
    logins = load_users(layout.console_users)  # the console's page: an operator, a viewer
    assert {user.role for user in logins.values()} == {"operator", "viewer"}
    operator = password_file(layout.console_users, "operator").read_text().strip()
    assert logins["operator"].accepts(operator)
    assert stat.S_IMODE(layout.console_users.stat().st_mode) == 0o600
    before = layout.password("har").read_text()
    capsys.readouterr()
    assert main(["certs", "--out", str(out)]) == 2
    assert f"{layout.ca} exists; pass --force" in capsys.readouterr().err
    assert layout.password("har").read_text() == before
    assert main(["certs", "--out", str(out), "--force"]) == 0
    assert layout.password("har").read_text() != before
    assert not load_users(layout.console_users)["operator"].accepts(operator)


def test_unusable_secrets_are_named_and_nothing_starts(
    secrets: Secrets, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    partial = tmp_path / "partial"
    partial.mkdir()
    for path in secrets.files(NAMES):
        if path.name != "har.key":
            (partial / path.name).write_bytes(path.read_bytes())
    before = sorted(partial.iterdir())
    assert main(["up", "--secure", "--secrets", str(partial), "--duration", "5"]) == 1
    output = capsys.readouterr()
    assert f"tandem up: {partial / 'har.key'}: no such file" in output.err
    assert "started" not in output.out
    assert sorted(partial.iterdir()) == before
    with pytest.raises(ConfigError, match=f"TANDEM_TLS_CA={tmp_path / 'nope.pem'}: no such"):
        BusConfig.from_env({"TANDEM_TLS_CA": str(tmp_path / "nope.pem")})
    two_lines = tmp_path / "two.password"
    two_lines.write_text("a\nb\n")
    config = BusConfig(user="har", password_file=str(two_lines))
    with pytest.raises(ConfigError, match=f"TANDEM_PASSWORD_FILE={two_lines}: expected one line"):
        config.zenoh_config()


# --- authentication and TLS ------------------------------------------------------------------


def test_a_client_without_credentials_cannot_connect(secure: SecureRouter) -> None:
    config = BusConfig(connect=(secure.endpoint,), tls_ca=str(secure.cell.secrets.ca))
    with pytest.raises(BusError):
        open_bus(config)


def test_a_wrong_password_or_user_is_refused(secure: SecureRouter, tmp_path: Path) -> None:
    wrong = tmp_path / "wrong.password"
    wrong.write_text("not-the-password\n")
    ca = str(secure.cell.secrets.ca)
    for user in ("har", "intruder"):
        config = BusConfig(
            connect=(secure.endpoint,), user=user, password_file=str(wrong), tls_ca=ca
        )
        with pytest.raises(BusError):
            open_bus(config)
    with open_bus(secure.config("har")):  # the right one is let in
        pass


def test_tls_is_required_and_verified(secure: SecureRouter, tmp_path: Path) -> None:
    right = secure.config("har")
    plain = BusConfig(
        connect=(f"tcp/127.0.0.1:{secure.port}",),
        user=right.user,
        password_file=right.password_file,
    )
    with pytest.raises(BusError):
        open_bus(plain)
    other = make_secrets(tmp_path / "other", ["har"])
    untrusted = BusConfig(
        connect=(secure.endpoint,),
        user=right.user,
        password_file=right.password_file,
        tls_ca=str(other.ca),
    )
    with pytest.raises(BusError):
        open_bus(untrusted)


# --- access control --------------------------------------------------------------------------


def test_only_the_controller_moves_the_robot(secure: SecureRouter, sim: object) -> None:
    with open_bus(secure.config("recorder")) as probe:
        states = Recorder(probe, TOPICS.joint_state)
        assert wait_for(states.heard_all, 10.0)
        index = states.latest(TOPICS.joint_state).names.index("left_s0")
        moved = {}
        for name in ("har", "planner", "sim", "controller"):
            with open_bus(secure.config(name)) as bus:
                publisher = bus.publisher(TOPICS.joint_command)
                time.sleep(0.2)  # time to learn of the sim's subscription, if allowed
                start = states.latest(TOPICS.joint_state).positions[index]
                for _ in range(30):
                    stamp = states.latest(TOPICS.joint_state).stamp
                    publisher.put(JointCommand(stamp=stamp, names=("left_s0",), velocities=(0.5,)))
                    time.sleep(0.01)
                time.sleep(0.3)
                moved[name] = states.latest(TOPICS.joint_state).positions[index] - start
    assert moved["har"] == moved["planner"] == moved["sim"] == 0.0, moved
    assert moved["controller"] > 0.01, moved  # the positive control: the same put, allowed


def test_only_the_planner_commands_the_robot(secure: SecureRouter) -> None:
    command = RobotCommand(id="c1", command="stop", arm="left")
    assert not delivered(secure, "har", "controller", TOPICS.robot_command, command)
    assert not delivered(secure, "human", "controller", TOPICS.robot_command, command)
    assert delivered(secure, "planner", "controller", TOPICS.robot_command, command)


def test_only_har_says_gestures_and_only_wearables_stream(secure: SecureRouter) -> None:
    gesture = Gesture(
        label="pick_up", confidence=1.0, t_start=0.0, t_end=0.0, wearer="x", seq=1, source="har"
    )
    imu = ImuBatch(wearer="operator", rate_hz=50.0, stamps=(0.0,), acceleration=((0.0, 0.0, 9.8),))
    assert not delivered(secure, "human", "planner", TOPICS.gesture, gesture)
    assert delivered(secure, "har", "planner", TOPICS.gesture, gesture)
    assert not delivered(secure, "har", "har", TOPICS.imu, imu)
    assert delivered(secure, "human", "har", TOPICS.imu, imu)


def test_the_foxglove_bridge_hears_the_cell_and_says_nothing(secure: SecureRouter) -> None:
    gesture = Gesture(
        label="pick_up", confidence=1.0, t_start=0.0, t_end=0.0, wearer="x", seq=1, source="har"
    )
    imu = ImuBatch(wearer="operator", rate_hz=50.0, stamps=(0.0,), acceleration=((0.0, 0.0, 9.8),))
    assert delivered(secure, "har", "foxglove", TOPICS.gesture, gesture)
    assert delivered(secure, "human", "foxglove", TOPICS.imu, imu)
    assert not delivered(secure, "foxglove", "planner", TOPICS.gesture, gesture)
    assert not delivered(secure, "foxglove", "har", TOPICS.imu, imu)


def test_mutual_tls_knows_principals_by_their_certificates(secrets: Secrets) -> None:
    router = SecureRouter(secrets, mtls=True)
    try:
        har = router.config("har")
        anonymous = BusConfig(
            connect=har.connect,
            user=har.user,
            password_file=har.password_file,
            tls_ca=har.tls_ca,
            mtls=False,
        )
        with pytest.raises(BusError):
            open_bus(anonymous)  # a password alone is not enough
        certificate_only = BusConfig(
            connect=har.connect,
            tls_ca=har.tls_ca,
            tls_cert=har.tls_cert,
            tls_key=har.tls_key,
            mtls=True,
        )
        with pytest.raises(BusError):
            open_bus(certificate_only)  # nor is a certificate alone
        command = RobotCommand(id="c1", command="stop", arm="left")
        assert not delivered(router, "har", "controller", TOPICS.robot_command, command)
        assert delivered(router, "planner", "controller", TOPICS.robot_command, command)
    finally:
        router.stop()


# --- the whole cell ----------------------------------------------------------------------------


@pytest.mark.slow
def test_the_demo_completes_in_a_secure_cell(tmp_path: Path) -> None:
    code, summary, log = run_demo(
        tmp_path,
        *("--backend", "kinematic", "--secure", "--secrets", str(tmp_path / "secrets")),
        timeout_s=300,
    )
    assert code == 0, log[-4000:]
    assert summary["solved"] is True
    assert summary["plan_executed"] == ["h8", "h4", "h2", "h1"]
    assert "access control by usernames" in log  # the router enforced the table all along
