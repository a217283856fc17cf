"""The typed, validated config system (YAML files under configs/, dotted overrides)."""

from bimapper.config.io import (
    RESOLVED_CONFIG_NAME,
    apply_overrides,
    config_from_dict,
    config_to_yaml,
    load_config,
    parse_override,
    resolve_config_path,
    save_config,
)
from bimapper.config.schema import (
    AMLConfig,
    ASLConfig,
    CamPlaneConfig,
    Config,
    DataConfig,
    DecoderConfig,
    EncoderConfig,
    FusionConfig,
    GridConfig,
    GVConfig,
    LossConfig,
    LVConfig,
    ModelConfig,
)
from bimapper.config.typed import from_data, to_data

__all__ = [
    "AMLConfig",
    "ASLConfig",
    "DecoderConfig",
    "EncoderConfig",
    "FusionConfig",
    "GVConfig",
    "LVConfig",
    "LossConfig",
    "ModelConfig",
    "RESOLVED_CONFIG_NAME",
    "CamPlaneConfig",
    "Config",
    "DataConfig",
    "GridConfig",
    "apply_overrides",
    "config_from_dict",
    "config_to_yaml",
    "from_data",
    "load_config",
    "parse_override",
    "resolve_config_path",
    "save_config",
    "to_data",
]
