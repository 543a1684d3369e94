import subprocess
import sys

import pytest

from hydrocyl import cli


# The commands of the README, in the order of the work.
COMMANDS = ["build-fmu", "validate", "validate-controller", "export-fmu", "cross-check", "export-ssp",
            "run", "plot", "reproduce", "sweep", "contest", "friction-study", "realism-study",
            "stiff-study", "input-hold-study", "experiment", "identify", "identify-study", "bench"]


def listed_commands(help_text: str) -> dict[str, str]:
    """Command -> its one-line purpose, as `hydrocyl --help` lists them (in order)."""
    commands: dict[str, str] = {}
    section = help_text.split("\ncommands:\n", 1)[1]
    for line in section.splitlines():
        if line.startswith("    ") and not line.startswith("     "):   # a command's own line
            name, _, purpose = line.strip().partition(" ")
            commands[name] = purpose.strip()
            last = name
        elif line.startswith("     ") and commands:                    # its purpose, continued
            commands[last] = f"{commands[last]} {line.strip()}".strip()
    return commands


def test_help_lists_the_commands_in_order_each_with_its_purpose():
    commands = listed_commands(cli.build_parser().format_help())
    assert list(commands) == COMMANDS
    for name, purpose in commands.items():
        assert len(purpose.split()) >= 3, f"{name}: no purpose in --help ({purpose!r})"


@pytest.mark.parametrize("name", COMMANDS)
def test_each_command_has_its_own_help(name, capsys):
    with pytest.raises(SystemExit) as exit_code:
        cli.main([name, "--help"])
    assert exit_code.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: hydrocyl {name} ")


def test_python_dash_m_runs_the_same_entry_point():
    result = subprocess.run([sys.executable, "-m", "hydrocyl", "--help"],
                            capture_output=True, text=True, check=True)
    assert "usage: hydrocyl" in result.stdout


def test_no_command_prints_help_and_fails(capsys):
    assert cli.main([]) == 2
    assert "usage: hydrocyl" in capsys.readouterr().out
