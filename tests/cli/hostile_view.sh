# fes run --view, --view-file and --plot: the catalogue of bad inputs
# (tests/cli/hostile.bash says what every row must do: exit 2, one line
# naming the value, nothing written, no output created or changed). Every
# row is refused before the link opens: no session, no server.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/hostile.bash"

printf 'hostile-view-token\n' >tok && chmod 600 tok
hostile_setup run -o=run.csv --json=run.json
base=(--model paper --gains 0.0935,0.0012,0.1511 --period 20 --ref 80@100 --connect 127.0.0.1:9
      --token-file tok)

# --- not loopback, or not ADDR:PORT ---
for a in 0.0.0.0:0 0.0.0.0:8080 10.0.0.1:80 192.168.1.20:8080 172.16.0.1:1 128.0.0.1:80 \
         255.255.255.255:80 '[::]:0' '[::2]:80' '[fe80::1]:80' '[::ffff:127.0.0.1]:80'; do
  reject address "--view: '$(re_quote "${a%:*}")' is not a loopback address" "${base[@]}" --view "$a"
done
for a in example.com:80 localhost.example:80 127.1:80 127.0.0.1.1:80 '::1:80' '[]:80' \
         'x:80' '127.0.0.01:80'; do
  reject address "--view: '$(re_quote "$a")' is not ADDR:PORT with a loopback ADDR" "${base[@]}" --view "$a"
done
for a in 127.0.0.1 localhost '[::1]' '[::1]80' '[::1' ':80' ''; do
  reject address "--view: '$(re_quote "$a")' is not ADDR:PORT" "${base[@]}" --view "$a"
done
for p in 65536 99999 -1 x 1e3 ' 80' '80 ' 0x50 123456; do
  reject port "--view: '127.0.0.1:$(re_quote "$p")': the port '$(re_quote "$p")' is not a number 0-65535" \
    "${base[@]}" --view "127.0.0.1:$p"
done
reject usage "--view-file needs --view" "${base[@]}" --view-file vf
reject usage "option '--view' needs a value" "${base[@]}" --view

# --- --plot: a figure's name, and outputs that cannot be written ---
for f in run.pdf run run.png.txt run.jpeg .; do
  reject plot "--plot $(re_quote "$f"): the name must end in .png or .svg" "${base[@]}" --plot "$f"
done
reject_unwritable --view-file -o run.csv "${base[@]}" --view 127.0.0.1:0
hostile_finish
