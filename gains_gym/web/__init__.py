"""The operator's web page: a local server over an experiment's store.

``gains-gym serve`` (and ``gains-gym tune --operator web``) start
:class:`~gains_gym.web.server.OperatorServer`, bound to 127.0.0.1 by default. The page shows
the current and the previous episode (videos, or metrics when a problem has no robot),
asks the paper's two questions, sends the answer, and shows the learning history. The
server validates every answer and commits it to the store before telling the page it was
accepted; the tuning process (:class:`~gains_gym.operators.web.WebOperator`) reads it from
there.
"""

from gains_gym.web.answers import parse_answer
from gains_gym.web.server import OperatorServer
from gains_gym.web.state import experiment_state

__all__ = ["OperatorServer", "experiment_state", "parse_answer"]
