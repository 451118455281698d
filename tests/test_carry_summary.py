"""genhoi.carry_metrics.carry_summary_line: the carry line of the `genhoi run` and `genhoi retarget` summaries."""

from __future__ import annotations

from genhoi.carry_metrics import carry_summary_line


def test_carry_line_reads_the_report_entry():
    carry = {"position_error_m": 0.1234, "yaw_error_deg": 7.6, "upright_on_ground": False, "drops_during_carry": 2}
    assert carry_summary_line(carry, "the put-down pose") == (
        "  carry              object 0.12 m from the put-down pose (needs ≤ 0.25 m), yaw error 8°, "
        "upright on the ground no, drops during the carry 2"
    )
    carry.update(upright_on_ground=True, drops_during_carry=0)
    assert carry_summary_line(carry, "the target").endswith(
        "the target (needs ≤ 0.25 m), yaw error 8°, upright on the ground yes, drops during the carry 0"
    )
