"""The runtime every service stands on; this module names its parts and the rules they keep.

A service declares its subscriptions, publishers, timers and hardware threads, then calls
``run()``. Zenoh's callbacks only copy the payload into a bounded inbox (never blocking Zenoh's
threads; payloads above the type's size limit are refused before they are copied; what
overflows is counted in ``dropped_overflow``); one worker, the main thread, decodes, validates
and calls the handlers in arrival order, and fires the timers, so service logic needs no
locks. The runtime holds the liveliness token ``huggiebot/<robot>/alive/<service>`` and
publishes a ServiceStatus every period.

No message and no handler can kill a service or pass unnoticed:

- Anything that fails to decode or validate is dropped as invalid: counted in
  ``dropped_invalid`` and logged, never raised. So is a message whose ``t`` is further than
  ``[runtime] max_skew_s`` from this host's clock (0 turns that off, for replays of old
  recordings); tools (``announce=False``, e.g. ``bus echo``) still receive such messages, and
  can ask ``skew_of(msg)`` to mark them.
- A handler or timer that raises is counted in ``handler_errors`` and logged (rate-limited);
  the service goes on serving.
- A *critical* handler, timer or alive watcher that raises is a failure of the service, and so
  is a hardware thread that raises, an exception escaping the worker, or an overflow of the
  priority inbox. On a failure the worker calls every ``on_failure`` action (the service's
  safe action, each guarded), publishes a last status with state ``failed``, closes cleanly,
  and ``run()`` returns EXIT_FAILED (70) so the supervisor restarts the service. A thread that
  returns normally is not a failure.
- Critical subscriptions and alive watchers feed a separate, bounded priority inbox that the
  worker always drains first, so a command never waits behind sensor traffic or is dropped
  by a full inbox. Critical publishers send reliably, at interactive-high priority, unbatched,
  and block rather than drop under congestion.

On SIGINT/SIGTERM the runtime undeclares everything, closes the session and returns 0.

The parts, one idea each:

- ``service_spec``: ``ServiceSpec``, how a service's ``run()`` is built from its settings and
  options (``options``: the command line declared onto the settings);
- ``service_settings``: ``ServiceSettings``, the bus, runtime and log sections;
- ``service``: ``Service``, the lifecycle, the worker loop and failure handling;
- ``service_inbox``: the bounded two-queue inbox;
- ``service_declarations``: publishers, subscriptions, timers, alive watchers, critical QoS;
- ``service_dispatch``: one inbox item decoded, validated and handled, guarded;
- ``service_status``: the counters and the ServiceStatus made from them;
- ``service_presence``: which services are alive, waiting for them;
- ``fault_injection``: ``HUGGIEBOT_FAULT_INJECTION=1`` and its two signals, for tests.
"""

from __future__ import annotations

from common.fault_injection import FAULT_INJECTION_ENV
from common.options import Option
from common.service import EXIT_FAILED, Service
from common.service_declarations import CRITICAL_QOS, Publisher
from common.service_inbox import PRIORITY_INBOX, Inbox
from common.service_presence import alive_services, wait_for_services
from common.service_settings import ServiceSettings
from common.service_spec import ServiceSpec
from common.service_status import Counters

__all__ = [
    "CRITICAL_QOS",
    "EXIT_FAILED",
    "FAULT_INJECTION_ENV",
    "PRIORITY_INBOX",
    "Counters",
    "Inbox",
    "Option",
    "Publisher",
    "Service",
    "ServiceSettings",
    "ServiceSpec",
    "alive_services",
    "wait_for_services",
]
