"""docs/configuration.md lists every INTERPRET_* variable of every part's settings class."""

from __future__ import annotations

from interpretrt.launcher.settings_catalog import PARTS, all_variable_names, installed_parts
from tests.deploy.compose_file import COMPOSE, CONFIGURATION_DOC, interpolated_variables


def test_the_catalogue_finds_the_parts_of_this_checkout() -> None:
    found = {path.rsplit(".", 1)[1] for _, path, _ in installed_parts()}
    assert {"JobsSettings", "LauncherSettings"} <= found
    assert len(found) <= len(PARTS)


def test_every_settings_variable_is_documented() -> None:
    page = CONFIGURATION_DOC.read_text()
    missing = sorted(name for name in all_variable_names() if f"`{name}`" not in page)
    assert not missing, (f"docs/configuration.md lacks {missing}: regenerate its tables with "
                         "`interpret settings`")


def test_every_variable_the_compose_file_sets_or_reads_is_documented() -> None:
    page = CONFIGURATION_DOC.read_text()
    text = COMPOSE.read_text()
    set_names = {line.split(":", 1)[0].strip() for line in text.splitlines()
                 if line.strip().startswith("INTERPRET_")}
    missing = sorted(name for name in set_names | interpolated_variables(text)
                     if f"`{name}`" not in page)
    assert not missing, f"docs/configuration.md lacks {missing}"
