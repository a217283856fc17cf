"""The machine a result came from, as result records and benchmark reports name it."""

from bimapper.machine import cpu_model, host_fingerprint


def test_cpu_model_is_read_from_cpuinfo_and_unknown_without_it(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC 7B13 64-Core Processor\n\n")
    assert cpu_model(info) == "AMD EPYC 7B13 64-Core Processor"
    assert cpu_model(tmp_path / "absent") == "unknown"


def test_host_fingerprint_changes_with_the_cpu_flags_and_machine_id_and_hides_them(tmp_path):
    info, mid = tmp_path / "cpuinfo", tmp_path / "machine-id"
    info.write_text("model name\t: AMD EPYC 9B14\nflags\t\t: fpu avx2 avx512f\n")
    mid.write_text("0123456789abcdef\n")
    first = host_fingerprint(info, mid)
    assert len(first) == 12 and int(first, 16) >= 0 and host_fingerprint(info, mid) == first
    assert "avx" not in first and "0123" not in first
    info.write_text("model name\t: AMD EPYC 9B14\nflags\t\t: avx512f fpu avx2\n")  # the same set, other order
    assert host_fingerprint(info, mid) == first
    info.write_text("model name\t: AMD EPYC 9B14\nflags\t\t: fpu avx2\n")  # same model name, no AVX-512
    assert host_fingerprint(info, mid) != first
    info.write_text("model name\t: AMD EPYC 9B14\nflags\t\t: fpu avx2 avx512f\n")
    mid.write_text("fedcba9876543210\n")
    assert host_fingerprint(info, mid) != first
