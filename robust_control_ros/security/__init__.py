"""DDS Security for the package's nodes: SROS2-layout keystores whose enclaves grant each node its own topics.

:mod:`.grants` holds the one table of what each node publishes, subscribes, answers and calls;
:mod:`.keystore` writes the CA, the signed governance and each enclave's identity and signed permissions;
:mod:`.launch` gives a run its security environment and ``--enclave`` arguments; :mod:`.fastdds` says whether
the installed Fast DDS can enforce any of it.  See docs/security.md.  No rclpy in this package.
"""
from robust_control_ros.security.grants import EnclaveGrants, enclave_grants, explicit_grants
from robust_control_ros.security.keystore import create_enclave, create_keystore, is_keystore
from robust_control_ros.security.launch import SecurityLaunch, security_launch

__all__ = ['EnclaveGrants', 'enclave_grants', 'explicit_grants', 'create_enclave', 'create_keystore', 'is_keystore',
           'SecurityLaunch', 'security_launch']
