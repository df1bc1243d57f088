"""`grasp param`: a running node's parameters over the standard rcl_interfaces services
(list, get, set, describe), as `ros2 param` does (layer: ROS)."""

from __future__ import annotations

import time

from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters

TYPE_NAMES = {ParameterType.PARAMETER_BOOL: "bool", ParameterType.PARAMETER_INTEGER: "integer",
              ParameterType.PARAMETER_DOUBLE: "double", ParameterType.PARAMETER_STRING: "string",
              ParameterType.PARAMETER_NOT_SET: "not set"}


class ParamError(Exception):
    """A node that is not there, a parameter it does not have, or a value it refused."""


def value_of(v: ParameterValue):
    return {ParameterType.PARAMETER_BOOL: v.bool_value, ParameterType.PARAMETER_INTEGER: v.integer_value,
            ParameterType.PARAMETER_DOUBLE: v.double_value, ParameterType.PARAMETER_STRING: v.string_value}.get(v.type)


def range_text(d) -> str:
    if d.floating_point_range:
        r = d.floating_point_range[0]
        return f"[{r.from_value:g}, {r.to_value:g}]"
    if d.integer_range:
        r = d.integer_range[0]
        return f"[{r.from_value}, {r.to_value}]" + (f" step {r.step}" if r.step > 1 else "")
    return ""


class ParamClient:
    """Clients of one node's parameter services; every call has a timeout."""

    def __init__(self, node, target: str, timeout: float = 10.0):
        import rclpy

        self.node, self.timeout, self._rclpy = node, timeout, rclpy
        self.target = "/" + target.strip("/")
        self._clients = {}
        for name, kind in (("list_parameters", ListParameters), ("get_parameters", GetParameters),
                           ("set_parameters", SetParameters), ("describe_parameters", DescribeParameters)):
            self._clients[name] = node.create_client(kind, f"{self.target}/{name}")

    def _call(self, name: str, request):
        cli = self._clients[name]
        if not cli.wait_for_service(timeout_sec=self.timeout):
            raise ParamError(f"node {self.target} is not running (no {self.target}/{name} service within {self.timeout:g} s)")
        future = cli.call_async(request)
        end = time.monotonic() + self.timeout
        while not future.done() and time.monotonic() < end:
            self._rclpy.spin_once(self.node, timeout_sec=0.05)
        if not future.done():
            raise ParamError(f"{self.target}/{name} did not answer within {self.timeout:g} s")
        return future.result()

    def names(self) -> list[str]:
        return sorted(self._call("list_parameters", ListParameters.Request()).result.names)

    def describe(self, names: list[str]) -> list:
        descs = list(self._call("describe_parameters", DescribeParameters.Request(names=names)).descriptors)
        # rclpy answers an unknown name with no descriptor at all (others with one NOT_SET)
        known = {d.name for d in descs if d.type != ParameterType.PARAMETER_NOT_SET}
        missing = [n for n in names if n not in known]
        if missing:
            raise ParamError(f"node {self.target} has no parameter '{missing[0]}' (it has: {', '.join(self.names())})")
        return descs

    def get(self, name: str):
        self.describe([name])
        return value_of(self._call("get_parameters", GetParameters.Request(names=[name])).values[0])

    def set(self, name: str, text: str):
        """Set ``name`` from its text, parsed by the parameter's declared type; the new value,
        or ParamError naming the range or the reason the node gave."""
        d = self.describe([name])[0]
        value = ParameterValue(type=d.type)
        try:
            if d.type == ParameterType.PARAMETER_INTEGER:
                value.integer_value = int(text)
            elif d.type == ParameterType.PARAMETER_DOUBLE:
                value.double_value = float(text)
            elif d.type == ParameterType.PARAMETER_BOOL:
                if text.lower() not in ("true", "false"):
                    raise ValueError(text)
                value.bool_value = text.lower() == "true"
            elif d.type == ParameterType.PARAMETER_STRING:
                value.string_value = text
            else:
                raise ParamError(f"parameter '{name}' of {self.target} has type {TYPE_NAMES.get(d.type, d.type)}: not settable here")
        except ValueError:
            raise ParamError(f"'{text}' is not a {TYPE_NAMES[d.type]} (parameter '{name}' of {self.target})") from None
        res = self._call("set_parameters", SetParameters.Request(parameters=[Parameter(name=name, value=value)])).results[0]
        if not res.successful:
            rng = range_text(d)
            why = res.reason or "refused"
            raise ParamError(f"{self.target} refused {name} = {text}" + (f": allowed range {rng}" if rng else "")
                             + (" (read-only: it takes effect only at start)" if d.read_only else "") + f"; the node said: {why}")
        return self.get(name)


def describe_text(d) -> str:
    lines = [f"Parameter name: {d.name}", f"  Type: {TYPE_NAMES.get(d.type, d.type)}", f"  Description: {d.description}"]
    rng = range_text(d)
    if rng:
        lines.append(f"  Range: {rng}")
    lines.append(f"  Read only: {'yes (a change needs a restart)' if d.read_only else 'no'}")
    return "\n".join(lines)
