"""The subscriptions an agent takes between ticks instead of waiting on them."""

from rclpy.callback_groups import CallbackGroup


class PolledGroup(CallbackGroup):
    """Subscriptions that no executor waits on or runs: their owner takes them (``poll``)."""

    def can_execute(self, entity) -> bool:
        """Return False: the executor never runs these; the node polls them."""
        return False

    def beginning_execution(self, entity) -> bool:
        """Return False: nothing of this group is run by an executor."""
        return False

    def ending_execution(self, entity) -> None:
        """Do nothing: nothing of this group is run by an executor."""
        pass

    def poll(self, subscriptions) -> int:
        """Take and handle every waiting message of this group's subscriptions; how many."""
        done = 0
        for sub in subscriptions:
            if not self.has_entity(sub):
                continue
            while True:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                sub.callback(taken[0])
                done += 1
        return done
