"""MCAP logs without ROS: message definitions, writer, reader, recording rules and replay planning."""

from .errors import (
    LogFileError, LogNotFoundError, LogFormatError, LogTruncatedError, LogProfileError,
    LogSchemaError, LogWriteError
)
from .reader import (
    MCAP_MAGIC, TopicInfo, LogSummary, RawMessage, DecodedMessage, McapLogReader, open_log,
    StreamResult, StreamingLogReader, RecoveryResult, recover_log, LogCheck, verify_log
)
from .recording import subscription_qos, has_header_first, duration_pair
from .replay import (
    INPUT_TYPES, ReplayOptions, ReplayTopic, ScheduledMessage, ReplayPlan, plan_replay, parse_remap
)
from .ros2msg import (
    SCHEMA_ENCODING, MESSAGE_ENCODING, SEPARATOR, MessageDefinitionSource, normalize_type_name,
    field_types, bundled_msgdefs_dir, default_definition_source
)
from .upgrade import root_fields, layout_upgrade
from .writer import (
    PROFILE, METADATA_NAME, QosProfile, RecordingInfo, WriterOptions, WriteSummary, McapFileWriter,
    McapLogWriter, qos_profiles_yaml, parse_qos_profiles_yaml, software_version,
    cdr_header_stamp_ns
)

__all__ = [
    'LogFileError', 'LogNotFoundError', 'LogFormatError', 'LogTruncatedError', 'LogProfileError',
    'LogSchemaError', 'LogWriteError', 'MCAP_MAGIC', 'TopicInfo', 'LogSummary', 'RawMessage',
    'DecodedMessage', 'McapLogReader', 'open_log', 'StreamResult', 'StreamingLogReader',
    'RecoveryResult', 'recover_log', 'LogCheck', 'verify_log', 'subscription_qos',
    'has_header_first', 'duration_pair', 'INPUT_TYPES', 'ReplayOptions', 'ReplayTopic',
    'ScheduledMessage', 'ReplayPlan', 'plan_replay', 'parse_remap', 'SCHEMA_ENCODING',
    'MESSAGE_ENCODING', 'SEPARATOR', 'MessageDefinitionSource', 'normalize_type_name',
    'field_types', 'bundled_msgdefs_dir', 'default_definition_source', 'root_fields',
    'layout_upgrade', 'PROFILE', 'METADATA_NAME',
    'QosProfile', 'RecordingInfo', 'WriterOptions', 'WriteSummary', 'McapFileWriter',
    'McapLogWriter', 'qos_profiles_yaml', 'parse_qos_profiles_yaml', 'software_version',
    'cdr_header_stamp_ns'
]
