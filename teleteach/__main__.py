from teleteach.cli import app

app(prog_name="teleteach")
