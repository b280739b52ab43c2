"""``phr check`` in process: the table, --json, and exit 2 naming the offending parts."""

import json

from phr_sim import cli


def test_check_closed_gait_passes(capsys, in_tmp):
    assert cli.main(["check", "--params", "closed_gait", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["passed"] is True and out["failures"] == [] and out["steps"] == 2


def test_check_old_closed_gait_exits_2_naming_the_parts(capsys, in_tmp):
    text = (cli_design := in_tmp / "old.toml")
    cli_design.write_text('[thigh_pendulum]\nr2_mm = [247.52, 118.32]\n[trunk]\ncom_forward_m = 0.0\nhip_pitch_m = 0.90\n'
                          'hip_half_width_m = 0.20\nmiddle_hip_half_width_m = 0.40\n[gait]\nstage_times_s = [0.08, 0.1, 0.1, 0.7]\n')
    assert cli.main(["check", "--params", str(text), "--steps", "1"]) == 2
    out = capsys.readouterr().out
    assert "design check FAILED" in out
    assert "pivot rr_thigh_cyl_base outside the trunk: 197.5 mm beyond its length, 68.3 mm beyond its height" in out
    assert "trunk_part and lf_thigh_part overlap 65.0 mm" in out
