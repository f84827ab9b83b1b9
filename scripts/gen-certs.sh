#!/usr/bin/env bash
# Generates the secrets of a secure deployment (README, "Security") into DIR (default: certs/,
# which git ignores):
#   ca.pem, ca-key.pem                   the project CA
#   controller.pem, controller-key.pem   server certificate, CN=controller, SAN 127.0.0.1 and localhost
#                                        (add more with VSJ_SERVER_SAN="DNS:host.example,IP:10.0.0.5")
#   orchestrator.pem, monitor.pem, dashboard.pem (+ -key.pem)   client certificates, CN = the identity
#   other-ca.pem, other-orchestrator.pem (+ keys)  an unrelated CA and a client certificate it signed
#                                        (CN=orchestrator), for the test that such a certificate is refused
#   rogue-server.pem (+ key), only with VSJ_TEST_CERTS=1: a server certificate from the CA whose CN
#                                        is not "controller", for the test of the clients' own ACL
#   usrpwd.txt                           the controller's user:password dictionary, random passwords
#   zenoh-secure-{controller,orchestrator,monitor,dashboard}.json5
#                                        config/zenoh-secure-*.json5 with @CERTS@ replaced by DIR's
#                                        absolute path and @ORCHESTRATOR_PASSWORD@, @MONITOR_PASSWORD@,
#                                        @DASHBOARD_PASSWORD@ by
#                                        the passwords of usrpwd.txt
# Idempotent: existing keys, certificates and passwords are kept; the configs are re-rendered.
# Needs openssl (Debian: apt-get install openssl).
set -euo pipefail

root="$(cd "$(dirname "$0")/.." && pwd)"
dir="${1:-$root/certs}"
days="${VSJ_CERT_DAYS:-825}"
server_san="IP:127.0.0.1,DNS:localhost${VSJ_SERVER_SAN:+,$VSJ_SERVER_SAN}"

command -v openssl >/dev/null || { echo "gen-certs: openssl not found (apt-get install openssl)" >&2; exit 1; }
umask 077
mkdir -p "$dir"
chmod 700 "$dir"
dir="$(cd "$dir" && pwd)"

# ca NAME CN: a self-signed CA certificate NAME.pem with its key NAME-key.pem
ca() {
    local name="$1" cn="$2"
    [ -f "$dir/$name.pem" ] && [ -f "$dir/$name-key.pem" ] && return
    openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$dir/$name-key.pem" 2>/dev/null
    openssl req -x509 -new -key "$dir/$name-key.pem" -sha256 -days "$days" -subj "/O=vsj-cosim/CN=$cn" \
        -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
        -out "$dir/$name.pem"
    echo "gen-certs: $dir/$name.pem"
}

# leaf NAME CN CA EXTENSIONS: NAME.pem and NAME-key.pem signed by CA
leaf() {
    local name="$1" cn="$2" issuer="$3" extensions="$4"
    [ -f "$dir/$name.pem" ] && [ -f "$dir/$name-key.pem" ] && return
    openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$dir/$name-key.pem" 2>/dev/null
    openssl req -new -key "$dir/$name-key.pem" -subj "/O=vsj-cosim/CN=$cn" -out "$dir/$name.csr"
    printf '%b' "$extensions" >"$dir/$name.ext"
    openssl x509 -req -in "$dir/$name.csr" -CA "$dir/$issuer.pem" -CAkey "$dir/$issuer-key.pem" \
        -CAcreateserial -sha256 -days "$days" -extfile "$dir/$name.ext" -out "$dir/$name.pem" 2>/dev/null
    rm -f "$dir/$name.csr" "$dir/$name.ext"
    echo "gen-certs: $dir/$name.pem (CN=$cn, issuer $issuer)"
}

client_ext='basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=clientAuth\n'
server_ext="basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth\nsubjectAltName=$server_san\n"

ca ca "vsj-cosim CA"
leaf controller controller ca "$server_ext"
leaf orchestrator orchestrator ca "$client_ext"
leaf monitor monitor ca "$client_ext"
leaf dashboard dashboard ca "$client_ext"
ca other-ca "unrelated CA"
leaf other-orchestrator orchestrator other-ca "$client_ext"
if [ "${VSJ_TEST_CERTS:-0}" = 1 ]; then
    # For the tests only: a server certificate that passes TLS for 127.0.0.1 but is not the
    # controller's (CN=rogue-server), as a publicly issued certificate for the host would.
    leaf rogue-server rogue-server ca "$server_ext"
fi

# One random password per connecting identity; the controller (the listener) needs none.
touch "$dir/usrpwd.txt"
for user in orchestrator monitor dashboard; do
    if ! grep -q "^$user:" "$dir/usrpwd.txt"; then
        echo "$user:$(openssl rand -hex 16)" >>"$dir/usrpwd.txt"
        echo "gen-certs: password for $user in $dir/usrpwd.txt"
    fi
done
password() { grep "^$1:" "$dir/usrpwd.txt" | head -n 1 | cut -d: -f2-; }

for identity in controller orchestrator monitor dashboard; do
    sed -e "s|@CERTS@|$dir|g" \
        -e "s|@ORCHESTRATOR_PASSWORD@|$(password orchestrator)|g" \
        -e "s|@MONITOR_PASSWORD@|$(password monitor)|g" \
        -e "s|@DASHBOARD_PASSWORD@|$(password dashboard)|g" \
        "$root/config/zenoh-secure-$identity.json5" >"$dir/zenoh-secure-$identity.json5"
done
# Certificates are public; keys, passwords and the configs that hold passwords stay 600 (umask 077:
# they are never readable by others, not even for a moment).
for pem in "$dir"/*.pem; do
    case "$pem" in *-key.pem) ;; *) chmod 644 "$pem" ;; esac
done
chmod 600 "$dir"/*-key.pem "$dir/usrpwd.txt" "$dir"/zenoh-secure-*.json5
echo "gen-certs: configs in $dir/zenoh-secure-{controller,orchestrator,monitor,dashboard}.json5"
