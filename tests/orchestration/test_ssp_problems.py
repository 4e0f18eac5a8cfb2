"""SSP problems: every problem of a bad SSP reported at once, each with its file and line.

An SSD with a problem on each marked line, an unreadable SSD, an archive without its SSD or an
FMU it names, and an export without an output (the round trips are in ``test_ssp.py``).
"""
from __future__ import annotations

import pytest

from orchestration import load_scenario
from orchestration.cli import main
from orchestration.cosim.scenario import ScenarioError

# -- problems, all at once, with lines ----------------------------------------------------------
BAD_SSD = """\
<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="bad"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription">
  <ssd:System name="root">
    <ssd:Elements>
      <ssd:Component name="gain" source="resources/CosimGain.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="y" kind="input"><ssc:Real/></ssd:Connector> <!-- KIND -->
          <ssd:Connector name="z" kind="output"><ssc:Real/></ssd:Connector> <!-- NOVAR -->
          <ssd:Connector name="steps" kind="output"><ssc:Integer/></ssd:Connector> <!-- TYPE -->
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="p">
                <ssv:Parameters>
                  <ssv:Parameter name="g"><ssv:String value="high"/></ssv:Parameter> <!-- PTYPE -->
                  <ssv:Parameter name="gg"><ssv:Real value="1"/></ssv:Parameter> <!-- PNAME -->
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
          <ssd:ParameterBinding source="more.ssv">
            <ssd:ParameterMapping source="map.ssm"/> <!-- MAPPING -->
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="lag" source="resources/CosimFirstOrder.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x" kind="output"><ssc:Real unit="s"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="p">
                <ssv:Parameters>
                  <ssv:Parameter name="u"><ssv:Real value="1.5"/></ssv:Parameter> <!-- BOUND -->
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="sub" source="sub.ssd" type="application/x-ssp-definition"/> <!-- SSD -->
      <ssd:System name="inner"/> <!-- NESTED -->
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="gain" startConnector="yy" endElement="lag" endConnector="u"/> <!-- NOCONN -->
      <ssd:Connection startElement="lag" startConnector="x" endElement="gain" endConnector="u">
        <ssc:LinearTransformation factor="2.0"/> <!-- LINEAR -->
      </ssd:Connection>
      <ssd:Connection startElement="gain" startConnector="y" endElement="lag" endConnector="u"/> <!-- TWICE -->
      <ssd:Connection startElement="sub" startConnector="out" endElement="gain" endConnector="u"/>
      <ssd:Connection startElement="lag" startConnector="x" endElement="gain" endConnector="u"/> <!-- UNIT -->
    </ssd:Connections>
    <ssd:SignalDictionaries> <!-- DICT -->
      <ssd:SignalDictionary name="signals" source="signals.ssb"/>
    </ssd:SignalDictionaries>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0"/> <!-- NOSTOP -->
</ssd:SystemStructureDescription>
"""

#: marker -> a piece of the problem reported on the marked line
EXPECTED = {
    "KIND": "connector 'y' of kind 'input' is an output",
    "NOVAR": "connector 'z': the FMU (CosimGain) has no such variable",
    "TYPE": "connector 'steps' is Integer, the FMU's variable is Real",
    "PTYPE": "'g' is Real; 'high' is not",
    "PNAME": "unknown parameter 'gg'",
    "MAPPING": "parameter mapping",
    "UNIT": "from 's' to 'm': unit conversion is not supported",
    "SSD": "of type 'application/x-ssp-definition'",
    "NESTED": "nested system 'inner'",
    "NOCONN": "declares no connector 'yy'",
    "LINEAR": "ssc:LinearTransformation",
    "TWICE": "has two sources",
    "DICT": "signal dictionaries",
    "NOSTOP": "'stop' is missing",
}


def _line(text: str, marker: str) -> int:
    (n,) = [i + 1 for i, line in enumerate(text.splitlines()) if f"<!-- {marker} -->" in line]
    return n


def test_every_problem_of_an_ssp_is_reported_at_once_with_its_line(tmp_path, test_fmus, capsys):
    (tmp_path / "resources").mkdir()
    for model in ("CosimGain", "CosimFirstOrder"):
        (tmp_path / "resources" / f"{model}.fmu").write_bytes(test_fmus[model].read_bytes())
    path = tmp_path / "bad.ssd"
    path.write_text(BAD_SSD, encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    problems = info.value.problems
    for marker, piece in EXPECTED.items():
        where = f"{path}:{_line(BAD_SSD, marker)}: "
        assert any(p.startswith(where) and piece in p for p in problems), \
            (marker, piece, "\n".join(problems))
    assert len(problems) == len(EXPECTED), "\n".join(problems)
    # the connection to the unsupported 'sub' is not reported again; the CLI says the same
    assert not any("'sub'" in p and "no component" in p for p in problems)
    assert main(["validate", str(path)]) == 2
    assert f"{len(EXPECTED)} problems" in capsys.readouterr().err


@pytest.mark.parametrize("change, piece", [
    (("<ssd:Component name=\"gain\" source=\"resources/CosimGain.fmu\">",
      "<ssd:Component name=\"gain\">"),
     ":8: not valid against the SSP 1.0 schema: Element "),
    (("<ssd:Elements>", "<ssd:Elements"), ":8: not well-formed XML"),
    (('version="1.0" name="bad"', 'version="2.0" name="bad"'), "this importer reads SSP 1.0"),
])
def test_an_unreadable_ssd_is_named_with_its_line(tmp_path, change, piece):
    path = tmp_path / "bad.ssd"
    path.write_text(BAD_SSD.replace(*change), encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert any(p.startswith(str(path)) and piece in p for p in info.value.problems), \
        info.value.problems


def test_export_needs_an_output(capsys):
    assert main(["export", "default"]) == 2
    assert "--ssp FILE.ssp and/or --toml FILE.toml" in capsys.readouterr().err
