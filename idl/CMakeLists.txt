# IDL compiled once (idlc, C99) into one static library, kestrel_msgs.
idlc_generate(TARGET kestrel_msgs_idl FILES placeholder.idl)
