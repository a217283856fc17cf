"""The machine a result came from, as result records and benchmark reports name it."""

from bimapper.machine import cpu_model


def test_cpu_model_is_read_from_cpuinfo_and_unknown_without_it(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC 7B13 64-Core Processor\n\n")
    assert cpu_model(info) == "AMD EPYC 7B13 64-Core Processor"
    assert cpu_model(tmp_path / "absent") == "unknown"
