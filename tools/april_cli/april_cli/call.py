"""``april call SERVICE TYPE REQUEST``: what ``ros2 service call`` does.

Fills the request from YAML, waits a bounded time for the service, prints the request and
the response. Ctrl-C gives up the wait.
"""

from april_cli.errors import CliError
from april_cli.interfaces import (
    get_interface,
    message_to_yaml,
    parse_yaml_mapping,
    set_message_fields,
)
from april_cli.send_goal import _indent
from april_cli.session import session


def call(service_name: str, type_name: str, request_yaml: str, timeout: float) -> int:
    """Call one service; returns the exit status (0 when it answered)."""
    service_type = get_interface(type_name, "srv")
    request = service_type.Request()
    set_message_fields(request, parse_yaml_mapping(request_yaml, "request"))
    with session("april_call") as (node, spin):
        client = node.create_client(service_type, service_name)
        if not spin.until(client.service_is_ready, timeout):
            if spin.interrupted.is_set():
                return 130
            raise CliError(f"no service '{service_name}' answered within {timeout:g} s")
        print("requester: making request:\n" + _indent(message_to_yaml(request)), flush=True)
        future = client.call_async(request)
        if not spin.until(future.done, timeout):
            if spin.interrupted.is_set():
                return 130
            raise CliError(f"service '{service_name}' did not answer within {timeout:g} s")
        print("response:\n" + _indent(message_to_yaml(future.result())), flush=True)
        return 0
