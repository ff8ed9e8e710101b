"""Only the SDO responses a transfer waits for reach canopen's SDO client.

canopen's ``SdoClient`` puts every frame on its response COB-ID (0x580 + node id) into ``SdoClient.responses``,
a ``queue.Queue`` without a bound, and takes the next entry of that queue as the answer to its request.  On a
bus where anything may appear on that identifier, frames nobody asked for pile up between transfers, and one
that arrives during a transfer is taken as the answer (the transfer then fails, or reads a wrong value).

:class:`SdoResponseGate` sits between the network and the client's ``on_response``.  It sees every request the
client sends and passes a response on only if it answers the outstanding one (CiA 301 §7.2.4.3):

* at most one response per request: an expedited or segmented transfer has exactly one per request, and an
  abort sent by the client has none;
* the server command specifier of a response to that request, or an abort;
* for an initiate request (upload or download), the same object (index, subindex) as the request.

Everything else is dropped and counted.  Block transfers (which the bridge does not use) answer one request
with many frames: their responses pass while the transfer runs, up to :data:`BLOCK_QUEUE_LIMIT` queued.
"""
import threading

__all__ = ['CCS_DOWNLOAD_SEGMENT', 'CCS_INITIATE_DOWNLOAD', 'CCS_INITIATE_UPLOAD', 'CCS_UPLOAD_SEGMENT', 'CCS_ABORT',
           'CCS_BLOCK_UPLOAD', 'CCS_BLOCK_DOWNLOAD', 'RESPONSE_SCS', 'SCS_ABORT', 'BLOCK_QUEUE_LIMIT',
           'SdoResponseGate']

#: Client command specifiers (bits 7-5 of byte 0 of a request).
CCS_DOWNLOAD_SEGMENT = 0
CCS_INITIATE_DOWNLOAD = 1
CCS_INITIATE_UPLOAD = 2
CCS_UPLOAD_SEGMENT = 3
CCS_ABORT = 4
CCS_BLOCK_UPLOAD = 5
CCS_BLOCK_DOWNLOAD = 6

#: Server command specifier of the response to each client command specifier (abort aside).
RESPONSE_SCS = {CCS_DOWNLOAD_SEGMENT: 1, CCS_INITIATE_DOWNLOAD: 3, CCS_INITIATE_UPLOAD: 2, CCS_UPLOAD_SEGMENT: 0}
#: Command specifier of an abort, either way.
SCS_ABORT = 4
#: Responses of a block transfer queued at most (127 segments of one block and its end).
BLOCK_QUEUE_LIMIT = 128


def _specifier(data):
    return data[0] >> 5 if data else None


class SdoResponseGate:
    """Filter between the bus and one canopen ``SdoClient``; install it before the node joins a network.

    Parameters
    ----------
    client : canopen.sdo.SdoClient
        Its ``send_request`` and ``on_response`` are wrapped (instance attributes over the class's methods).

    Attributes
    ----------
    dropped : int
        Responses dropped since the gate was installed: outside a transfer, a second one to a request, or
        one that does not answer the request.
    """

    def __init__(self, client):
        self.client = client
        self.dropped = 0
        self._lock = threading.Lock()
        self._request = None          # bytes of the outstanding request, None once answered
        self._send = client.send_request
        self._deliver = client.on_response
        client.send_request = self.send_request
        client.on_response = self.on_response

    def send_request(self, request):
        """Record ``request`` as the outstanding one, then let the client send it."""
        with self._lock:
            request = bytes(request)
            self._request = request if _specifier(request) != CCS_ABORT else None
        self._send(request)

    def on_response(self, can_id, data, timestamp):
        """Pass a frame from the response COB-ID on to the client if it answers the outstanding request."""
        data = bytes(data)
        with self._lock:
            request = self._request
            if request is None or not self._answers(request, data):
                self.dropped += 1
                return
            if _specifier(request) not in (CCS_BLOCK_UPLOAD, CCS_BLOCK_DOWNLOAD):
                self._request = None
        self._deliver(can_id, data, timestamp)

    def _answers(self, request, data):
        if len(data) != 8:
            return False                  # an SDO frame always has 8 bytes
        ccs, scs = _specifier(request), _specifier(data)
        if ccs in (CCS_BLOCK_UPLOAD, CCS_BLOCK_DOWNLOAD):
            return self.client.responses.qsize() < BLOCK_QUEUE_LIMIT
        if ccs in (CCS_INITIATE_DOWNLOAD, CCS_INITIATE_UPLOAD) and data[1:4] != request[1:4]:
            return False                  # another object than the one asked for
        return scs == SCS_ABORT or scs == RESPONSE_SCS.get(ccs)
