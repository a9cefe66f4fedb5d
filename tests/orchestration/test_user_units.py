"""Model errors on the command line in the units the user typed (ft, deg), SI in brackets."""
from orchestration.cli import main
from orchestration.user_units import thesis_units


def test_a_quantity_and_its_range_are_rewritten_and_other_names_kept():
    assert thesis_units("altitude_m=18288 is outside the allowed range [25908, 41148] (envelope)") == (
        "altitude_ft=60000 (altitude_m=18288) is outside the allowed range [85000, 135000] ft"
        " ([25908, 41148] m) (envelope)")
    assert thesis_units("gamma_rad=0.349066, mach=8.89, thrust_N_m=5") == \
        "gamma_deg=20 (gamma_rad=0.349066), mach=8.89, thrust_N_m=5"
    assert thesis_units("pitch_rate_rad_s=0.1") == "pitch_rate_deg_s=5.72958 (pitch_rate_rad_s=0.1)"


def test_trim_reports_in_feet_and_degrees(capsys):
    assert main(["trim", "--mach", "8.89", "--altitude-ft", "60000"]) == 2
    err = capsys.readouterr().err
    assert "altitude_ft=60000 (altitude_m=18288)" in err and "[85000, 135000] ft" in err
    assert main(["trim", "--mach", "8.89", "--altitude-ft", "104007", "--gamma-deg", "20"]) == 2
    assert "gamma_deg=20 (gamma_rad=0.349066)" in capsys.readouterr().err
