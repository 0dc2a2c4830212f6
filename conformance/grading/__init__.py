"""Student submissions: folders of shaders, binding profiles, GLSL inspection."""
